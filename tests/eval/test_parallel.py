"""Sweeps with several model episodes in flight (`parallel`), on the scripted backend's batch schedule: records
as episodes finish, the same records as one at a time, K in every record, resume after SIGKILL and Ctrl-C."""

from __future__ import annotations

import inspect
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from nlap_local.backends.protocol import GenerationRequest
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError
from nlap_local.eval.recdiff import TIMING_FIELDS, run_differences
from nlap_local.eval.run import SettingsChanged, SweepInterrupted, run_sweep, store_for
from nlap_local.eval.store import cell_key
from nlap_local.eval.sweep import SweepConfig, cells, validate
from tests.waiting import wait_for

MODEL = "smollm2-135m-instruct-q4_1"  # a catalog id; the factories below answer for it with a script


def reply(request: GenerationRequest) -> str:
    """Replies of different lengths, so that episodes started together finish out of order."""
    words = 3 + len(request.messages[-1].content) % 11
    return " ".join(["maybe"] * words)


def scripted(sequences: int):
    return lambda model: ScriptedBackend(reply, model_id=model, sequences=sequences)


def sweep(**overrides: object) -> SweepConfig:
    fields: dict[str, object] = {"tasks": ("rotate", "visual_manipulation", "rearrange"), "episodes": 3,
                                 "models": (MODEL, "oracle"), "conditions": ("cot", "no_cot"), "workers": 1}
    return validate(SweepConfig(**{**fields, **overrides}))  # type: ignore[arg-type]


def test_k_in_flight_gives_the_records_of_one_at_a_time_as_they_finish(tmp_path: Path) -> None:
    one, four = tmp_path / "one", tmp_path / "four"
    run_sweep(sweep(), one, progress=False, factory=scripted(1))
    run_sweep(sweep(parallel=4), four, progress=False, factory=scripted(4))
    config = sweep()
    first, batched = (store_for(run).load().records for run in (one, four))
    assert {cell_key(r) for r in batched} == {c.key for c in cells(config)} and len(batched) == 27
    # every field but timings, K and the fingerprint (K is one of its settings) is the same, transcripts too
    assert run_differences(one, four, ignore=TIMING_FIELDS | {"parallel", "fingerprint", "settings"}) == []
    assert {r["parallel"] for r in first} == {1} and {r["parallel"] for r in batched} == {4}
    model_keys = [cell_key(r) for r in batched if r["model"] == MODEL]
    run_order = [c.key for c in cells(config) if c.model == MODEL]
    assert sorted(model_keys) == sorted(run_order) and model_keys != run_order  # written as they finished
    assert all(r["settings"]["parallel"] == 4 for r in batched if r["model"] == MODEL)
    assert all("parallel" not in r["settings"] for r in batched if r["model"] == "oracle")  # K changes no baseline


def test_the_same_k_gives_identical_records(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for run in (a, b):
        run_sweep(sweep(parallel=3), run, progress=False, factory=scripted(3))
    assert run_differences(a, b) == []
    order = [[cell_key(r) for r in store_for(run).load().records] for run in (a, b)]
    assert order[0] == order[1]  # the schedule, and so the file's order, is deterministic too


def test_resuming_with_another_k_names_the_setting_that_changed(tmp_path: Path) -> None:
    run_sweep(sweep(models=(MODEL,)), tmp_path, progress=False, factory=scripted(1))
    with pytest.raises(SettingsChanged, match=r"parallel: \(unset\) -> 4 \(18 cells\)"):
        run_sweep(sweep(models=(MODEL,), parallel=4), tmp_path, progress=False, factory=scripted(4))
    again = run_sweep(sweep(models=(MODEL,), parallel=4), tmp_path, progress=False, factory=scripted(4),
                      rerun_changed=True)
    assert again.rerun_changed == 18 and {r["parallel"] for r in store_for(tmp_path).load().records} == {4}


def test_batch_invariant_records_say_so_and_resume_at_any_k_but_not_in_the_other_mode(tmp_path: Path) -> None:
    run_sweep(sweep(models=(MODEL,), parallel=2, batch_invariant=True), tmp_path, progress=False, factory=scripted(2))
    records = store_for(tmp_path).load().records
    assert len(records) == 18 and all(r["batch_invariant"] and r["parallel"] == 2 for r in records)
    assert all(r["settings"]["batch_invariant"] and "parallel" not in r["settings"] for r in records)
    # the same text at any K is the mode's promise, so K is no setting of its records: nothing reruns
    again = run_sweep(sweep(models=(MODEL,), parallel=4, batch_invariant=True), tmp_path, progress=False,
                      factory=scripted(4))
    assert again.skipped == 18 and again.ran == 0
    with pytest.raises(SettingsChanged, match=r"batch_invariant: True -> \(unset\)"):
        run_sweep(sweep(models=(MODEL,), parallel=4), tmp_path, progress=False, factory=scripted(4))


def test_speculation_is_a_setting_of_default_mode_records_and_none_of_batch_invariant_ones(tmp_path: Path) -> None:
    fast, invariant = tmp_path / "fast", tmp_path / "invariant"
    run_sweep(sweep(models=(MODEL,), parallel=2, speculate=3), fast, progress=False, factory=scripted(2))
    assert all(r["settings"]["speculate"] == 3 for r in store_for(fast).load().records)
    with pytest.raises(SettingsChanged, match=r"speculate: 3 -> \(unset\)"):  # its guessed rows may round apart
        run_sweep(sweep(models=(MODEL,), parallel=2), fast, progress=False, factory=scripted(2))
    # batch-invariant, a kept guess is what a one-token step computes: the same records, nothing reruns
    run_sweep(sweep(models=(MODEL,), parallel=2, batch_invariant=True, speculate=3), invariant, progress=False,
              factory=scripted(2))
    assert not any("speculate" in r["settings"] for r in store_for(invariant).load().records)
    again = run_sweep(sweep(models=(MODEL,), parallel=4, batch_invariant=True), invariant, progress=False,
                      factory=scripted(4))
    assert again.skipped == 18 and again.ran == 0
    with pytest.raises(ConfigError, match=r"speculate must be 0 \.\. 16"):
        sweep(speculate=17)


def test_ctrl_c_with_episodes_in_flight_keeps_the_finished_ones_and_resumes(tmp_path: Path) -> None:
    calls = 0

    def interrupted(request: GenerationRequest) -> str:
        nonlocal calls
        calls += 1
        if calls == 9:
            raise KeyboardInterrupt
        return reply(request)

    config = sweep(models=(MODEL,), parallel=4)
    with pytest.raises(SweepInterrupted, match="resume"):
        run_sweep(config, tmp_path, progress=False,
                  factory=lambda m: ScriptedBackend(interrupted, model_id=m, sequences=4))
    kept = store_for(tmp_path).load().records
    assert 0 < len(kept) < 9  # the episodes that finished before the ninth request, nothing in flight
    result = run_sweep(config, tmp_path, progress=False, factory=scripted(4))
    assert result.skipped == len(kept) and result.ran == 18 - len(kept)
    final = store_for(tmp_path).load()
    assert len(final.records) == 18 == len({cell_key(r) for r in final.records}) and final.duplicates == 0


# The model answers `hold` requests, then blocks until killed, with 4 episodes in flight.
HELD_SWEEP = textwrap.dedent("""
    from __future__ import annotations
    import sys, threading
    from pathlib import Path
    from nlap_local.backends.scripted import ScriptedBackend
    from nlap_local.eval.run import run_sweep
    from nlap_local.eval.sweep import SweepConfig, validate
""") + inspect.getsource(reply) + textwrap.dedent(f"""
    hold = int(sys.argv[2]) if len(sys.argv) > 2 else None
    calls = 0

    def held(request):
        global calls
        calls += 1
        if hold is not None and calls > hold:
            Path(sys.argv[1], "blocked").touch()
            threading.Event().wait()
        return reply(request)

    config = validate(SweepConfig(tasks=("rotate", "visual_manipulation", "rearrange"), episodes=3,
                                  models=("{MODEL}",), conditions=("cot", "no_cot"), parallel=4))
    run_sweep(config, Path(sys.argv[1]), progress=False,
              factory=lambda m: ScriptedBackend(held, model_id=m, sequences=4))
""")


def test_sigkill_with_episodes_in_flight_then_restart_ends_with_one_record_per_cell(tmp_path: Path) -> None:
    script = tmp_path / "held_sweep.py"
    script.write_text(HELD_SWEEP, encoding="utf-8")
    run_dir = tmp_path / "run"
    records = run_dir / "records.jsonl"
    process = subprocess.Popen([sys.executable, str(script), str(run_dir), "8"])
    try:
        # the ninth request is drawn once five episodes have finished (their records written), and blocks:
        # four episodes are in flight when the kill lands
        wait_for((run_dir / "blocked").exists, what="the ninth request")
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=60) == -signal.SIGKILL
    finally:
        process.kill()
    kept = records.read_bytes()
    assert kept.endswith(b"\n") and 5 <= kept.count(b"\n") < 8
    subprocess.run([sys.executable, str(script), str(run_dir)], check=True, timeout=300)
    loaded = store_for(run_dir).load()
    assert loaded.duplicates == 0 and loaded.torn_tail_bytes == 0
    assert len(loaded.records) == 18 and len({cell_key(r) for r in loaded.records}) == 18
    assert records.read_bytes().startswith(kept)  # nothing finished before the kill was lost or rewritten
