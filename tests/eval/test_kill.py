"""SIGKILL of a real `nlap eval` inside a record write and while baseline workers run; the restart ends with
exactly one complete record per cell. (Between episodes and Ctrl-C: test_run.py; inside an LLM call:
test_real_model_sweeps.py.)"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

from nlap_local.eval.store import TORN_WRITE_ENV, RecordStore, cell_key
from tests.waiting import wait_for

BASE = ["eval", "--model", "perfect-text", "--no-transcripts", "--no-report", "--quiet"]


def start(run: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "nlap_local", *BASE, *args, "--out", str(run)],
                            env={**os.environ, **(env or {})}, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def finish(run: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *BASE, *args, "--out", str(run)],
                          capture_output=True, text=True, timeout=180, check=False)


def one_record_per_cell(run: Path, cells: int) -> list[dict[str, object]]:
    loaded = RecordStore(run / "records.jsonl").load()
    assert loaded.duplicates == 0 and loaded.torn_tail_bytes == 0
    assert len(loaded.records) == cells == len({cell_key(r) for r in loaded.records})
    return list(loaded.records)


def test_sigkill_inside_a_record_write_leaves_half_a_line_that_the_restart_redoes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    records, marker = run / "records.jsonl", run / "records.jsonl.torn"
    args = ("--tasks", "rotate", "--episodes", "5", "--workers", "1")
    process = start(run, *args, env={TORN_WRITE_ENV: "3"})  # the 3rd record write stops halfway
    wait_for(marker.exists, what="the torn third record write")
    process.send_signal(signal.SIGKILL)
    assert process.wait(timeout=60) == -signal.SIGKILL
    on_disk = records.read_bytes()
    whole, torn = on_disk[: on_disk.rfind(b"\n") + 1], on_disk[on_disk.rfind(b"\n") + 1:]
    assert whole.count(b"\n") == 2 and torn.startswith(b'{"') and len(torn) > 100  # really half a record
    assert RecordStore(records).load(repair=False).torn_tail_bytes == len(torn)
    done = finish(run, *args)
    assert done.returncode == 0, done.stderr
    assert f"cut a torn last record ({len(torn)} bytes); that episode runs again" in done.stderr
    final = one_record_per_cell(run, 5)
    assert records.read_bytes().startswith(whole)  # the two finished records were kept byte for byte
    assert [r["seed"] for r in final] == [0, 1, 2, 3, 4]  # seed 2, the torn one, was redone in its place


def test_sigkill_while_baseline_workers_run_leaves_no_orphans_and_resumes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    records = run / "records.jsonl"
    args = ("--model", "oracle", "--tasks", "rotate,visual_manipulation", "--episodes", "15", "--workers", "2")
    process = start(run, *args)
    group = process.pid  # the sweep, its forkserver, its workers and the resource tracker
    try:
        wait_for(lambda: records.exists() and records.read_bytes().count(b"\n") >= 4, what="four records")
        assert len(members(group)) >= 4, "workers should be running"
        process.send_signal(signal.SIGKILL)  # the sweep alone, as the OOM killer would
        assert process.wait(timeout=60) == -signal.SIGKILL
        # the workers notice and exit; nothing lingers (they take about a second; the deadline only ends a hang)
        wait_for(lambda: members(group) == [], what="the orphaned workers to exit")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(group, signal.SIGKILL)  # whatever a failed check left behind
    kept = records.read_bytes()
    assert 4 <= kept.count(b"\n") < 60, "the kill must land mid-sweep"
    done = finish(run, *args)
    assert done.returncode == 0, done.stderr
    one_record_per_cell(run, 60)
    assert records.read_bytes().startswith(kept[: kept.rfind(b"\n") + 1])


def members(group: int) -> list[int]:
    """Live processes of a process group (zombies excluded)."""
    alive = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            alive.append(int(entry.name))
    return alive
