"""The real default model (SmolLM2-135M, llama.cpp, greedy) in a two-episode `nlap eval`: a second run, killed
by SIGKILL inside an LLM call and restarted, gives the same records but for timings, losing and changing nothing; the
same with both episodes in flight (`--parallel 2`), against an uninterrupted run at that K; in the
batch-invariant mode K = 1 and K = 2 with guessed tokens give the same records."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.backends.catalog import DEFAULT_MODEL, ModelEntry, get_entry
from nlap_local.eval.recdiff import TIMING_FIELDS, record_differences, run_differences
from nlap_local.eval.store import RecordStore, cell_key
from tests.waiting import wait_for

# Two cells of different tasks: the second prompt shares only the system prompt with the first, so its
# prefill runs for seconds, a wide window to kill in. `zero_shot` (no example: 1,268 prompt tokens to evaluate
# against 2,296 for `cot`) and 48 tokens keep each episode near 3 s on 2 cores.
SWEEP = ["eval", "--model", DEFAULT_MODEL, "--tasks", "rotate,visual_manipulation", "--episodes", "1",
         "--condition", "zero_shot", "--max-tokens", "48", "--workers", "1", "--no-report", "--quiet"]


def command(run: Path) -> list[str]:
    return [sys.executable, "-m", "nlap_local", *SWEEP, "--out", str(run)]


def complete(run: Path) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(command(run), capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture(scope="module")
def reference(default_model: ModelEntry, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One uninterrupted run of the sweep (`default_model` pulls the model first on a fresh machine)."""
    run = tmp_path_factory.mktemp("reference") / "run"
    complete(run)
    records = RecordStore(run / "records.jsonl").load().records
    assert len(records) == 2 and all(r["backend"] == "llama_cpp" and r["completion_tokens"] > 0 for r in records)
    return run


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime, all threads


def test_a_second_run_killed_inside_an_llm_call_and_restarted_gives_the_references_records(reference: Path,
                                                                                           tmp_path: Path) -> None:
    """A second greedy run of the sweep, SIGKILLed inside its second LLM call and restarted: the episode the
    killed process finished has the reference's record, field for field, and the redone one differs only in the
    prompt tokens it could reuse (none, in a fresh process). One run serves as both the repeat and the restart:
    each would decode the same two episodes again."""
    run = tmp_path / "run"
    records = run / "records.jsonl"
    model_file = str(get_entry(DEFAULT_MODEL).cache_path)
    process = subprocess.Popen(command(run), stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for(lambda: records.exists() and records.read_bytes().count(b"\n") >= 1, 300, "the first record")
        start = cpu_seconds(process.pid)
        # a full CPU second past the first record with no second one: only the second prompt's prefill or
        # decode takes that long (describing and rendering take ~0.1 s)
        wait_for(lambda: cpu_seconds(process.pid) - start >= 1.0, what="the second LLM call")
        assert model_file in Path(f"/proc/{process.pid}/maps").read_text()  # llama.cpp holds the weights
        assert records.read_bytes().count(b"\n") == 1, "the kill must land inside the second LLM call"
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=60) == -signal.SIGKILL
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    kept = records.read_bytes()
    assert kept.count(b"\n") == 1 and kept.endswith(b"\n")
    [finished] = RecordStore(records).load().records
    same_cell = [r for r in RecordStore(reference / "records.jsonl").load().records if cell_key(r) == cell_key(finished)]
    assert record_differences(same_cell, [finished]) == []  # every field but the timing ones
    done = complete(run)
    assert "resuming" in done.stderr and "1 of 2 episodes already done" in done.stderr
    loaded = RecordStore(records).load()
    assert len(loaded.records) == 2 == len({cell_key(r) for r in loaded.records}) and loaded.duplicates == 0
    assert records.read_bytes().startswith(kept)
    # The redone episode ran in a fresh process, so llama.cpp had no cached system prompt to reuse: that
    # count differs by design; the text and every other field must not.
    assert run_differences(reference, run, ignore=TIMING_FIELDS | {"prompt_tokens_reused"}) == []


def test_batch_invariant_gives_the_same_records_one_at_a_time_and_two_in_flight(default_model: ModelEntry,
                                                                                   tmp_path: Path) -> None:
    """`--batch-invariant`: the records of K = 1 and of K = 2 guessing 3 tokens a step (`--speculate 3`) differ
    only in timings, K and the guesses, and a folder run at one K resumes at the other with nothing to redo."""
    one, two = tmp_path / "one", tmp_path / "two"
    for run, extra in ((one, ["--parallel", "1"]), (two, ["--parallel", "2", "--speculate", "3"])):
        subprocess.run([*command(run), "--batch-invariant", *extra], capture_output=True, text=True, timeout=300,
                       check=True)
    assert run_differences(one, two, ignore=TIMING_FIELDS | {"parallel", "speculate"}) == []
    records = RecordStore(one / "records.jsonl").load().records
    assert len(records) == 2 and all(r["batch_invariant"] and r["completion_tokens"] > 0 for r in records)
    assert {r["speculate"] for r in RecordStore(two / "records.jsonl").load().records} == {3}
    done = subprocess.run([*command(one), "--batch-invariant", "--parallel", "2", "--speculate", "3"],
                          capture_output=True, text=True, timeout=300, check=True)
    assert "2 of 2 episodes already done" in done.stderr, done.stderr


def test_two_in_flight_killed_and_restarted_give_an_uninterrupted_runs_records(reference: Path,
                                                                             tmp_path: Path) -> None:
    """`--parallel 2`: both episodes decode together, in one context. A SIGKILL while both LLM calls are in
    flight, then a restart, ends with one record per cell, and they are the records of an uninterrupted run at
    the same K (the restart runs both episodes afresh, so even the reused prompt tokens agree)."""
    whole, run = tmp_path / "whole", tmp_path / "run"
    subprocess.run([*command(whole), "--parallel", "2"], capture_output=True, text=True, timeout=300, check=True)
    records = run / "records.jsonl"
    process = subprocess.Popen([*command(run), "--parallel", "2"], stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        model_file = str(get_entry(DEFAULT_MODEL).cache_path)
        wait_for(lambda: model_file in Path(f"/proc/{process.pid}/maps").read_text(), 300, "the model to load")
        start = cpu_seconds(process.pid)
        wait_for(lambda: cpu_seconds(process.pid) - start >= 1.0, what="the batched LLM calls")
        assert not records.exists() or records.read_bytes() == b"", "the kill must land before either finished"
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=60) == -signal.SIGKILL
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    done = subprocess.run([*command(run), "--parallel", "2"], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    loaded = RecordStore(records).load()
    assert len(loaded.records) == 2 == len({cell_key(r) for r in loaded.records}) and loaded.duplicates == 0
    assert {r["parallel"] for r in loaded.records} == {2}
    assert all(r["valid_plan"] or r["finish_reason"] == "length" for r in loaded.records)
    assert run_differences(whole, run) == []


def test_a_prompt_the_window_cannot_hold_names_the_setting_and_a_wider_window_runs_it(default_model: ModelEntry,
                                                                                       tmp_path: Path) -> None:
    args = [sys.executable, "-m", "nlap_local", "eval", "--model", default_model.id, "--tasks", "rotate",
            "--episodes", "1", "--condition", "zero_shot", "--max-tokens", "16", "--no-report", "--quiet"]
    narrow = subprocess.run([*args, "--n-ctx", "256", "--out", str(tmp_path / "narrow")], capture_output=True,
                            text=True, timeout=300, check=False)
    assert narrow.returncode != 0 and "exceeds the context window (256)" in narrow.stderr
    assert "--n-ctx" in narrow.stderr
    wide = subprocess.run([*args, "--n-ctx", "2048", "--out", str(tmp_path / "wide")], capture_output=True,
                          text=True, timeout=300, check=False)
    assert wide.returncode == 0, wide.stderr
    [record] = RecordStore(tmp_path / "wide" / "records.jsonl").load().records
    assert record["settings"]["n_ctx"] == 2048 and record["reason"] != "backend_error"
