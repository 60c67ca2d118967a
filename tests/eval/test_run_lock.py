"""One writer per run folder: a second `nlap eval` on a folder in use is refused; a dead holder frees it."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.eval.run import run_sweep, store_for
from nlap_local.eval.run_lock import RunFolderBusy, run_folder_lock
from nlap_local.eval.sweep import SweepConfig, validate

HOLD = ("import sys\nfrom pathlib import Path\nfrom nlap_local.eval.run_lock import run_folder_lock\n"
        "with run_folder_lock(Path(sys.argv[1])):\n    print('held', flush=True)\n    sys.stdin.read()\n")


def holder(run_dir: Path) -> subprocess.Popen[str]:
    """Another process that holds the folder's lock until its stdin closes."""
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(run_dir)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None and process.stdout.readline() == "held\n"
    return process


def small_sweep() -> SweepConfig:
    return validate(SweepConfig(tasks=("rotate",), episodes=2, models=("oracle",), conditions=("cot",), workers=1))


def test_a_second_writer_is_refused_and_runs_once_the_first_is_gone(tmp_path: Path) -> None:
    other = holder(tmp_path)
    try:
        with pytest.raises(RunFolderBusy, match=rf"being written by another nlap eval \(pid {other.pid}, since "):
            run_sweep(small_sweep(), tmp_path, progress=False)
        assert not store_for(tmp_path).path.exists()  # refused before anything was read or written
        cli = subprocess.run([sys.executable, "-m", "nlap_local", "eval", "--tasks", "rotate", "--episodes", "1",
                              "--model", "oracle", "--out", str(tmp_path), "--no-report"],
                             capture_output=True, text=True, timeout=120)
        assert cli.returncode != 0 and f"pid {other.pid}" in cli.stderr and "Traceback" not in cli.stderr
    finally:
        assert other.stdin is not None
        other.stdin.close()
        other.wait(timeout=30)
    assert run_sweep(small_sweep(), tmp_path, progress=False).ran == 2


def test_a_killed_holder_leaves_no_stale_lock(tmp_path: Path) -> None:
    other = holder(tmp_path)
    other.send_signal(signal.SIGKILL)
    other.wait(timeout=30)
    assert run_sweep(small_sweep(), tmp_path, progress=False).ran == 2


def test_the_lock_is_released_when_a_sweep_stops_with_an_error(tmp_path: Path) -> None:
    with pytest.raises(ZeroDivisionError), run_folder_lock(tmp_path):
        raise ZeroDivisionError
    with run_folder_lock(tmp_path):  # not still held by this process
        pass
    assert "pid" in (tmp_path / ".lock").read_text(encoding="utf-8")
