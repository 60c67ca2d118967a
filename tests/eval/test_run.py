"""Sweeps end to end with the scripted backend: the records written, resume, SIGKILL mid-run, Ctrl-C."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from nlap_local.backends.protocol import common_prefix_length
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.eval.run import run_sweep, store_for
from nlap_local.eval.store import cell_key
from nlap_local.eval.sweep import SweepConfig, cells, validate
from tests.waiting import wait_for

MODEL = "smollm2-135m-instruct-q4_1"  # a catalog id; the factory below answers for it with a script
REPLY = "I am not sure which object to move."
PROVENANCE = ("task_version", "model_sha256", "prompt_hash", "package_version", "git_revision", "backend")


def scripted(model: str) -> ScriptedBackend:
    return ScriptedBackend(lambda request: REPLY, model_id=model)


def sweep(**overrides: object) -> SweepConfig:
    fields: dict[str, object] = {"tasks": ("rotate", "visual_manipulation"), "episodes": 2,
                                 "models": (MODEL, "oracle", "perfect-text"), "conditions": ("cot", "no_cot")}
    return validate(SweepConfig(**{**fields, **overrides}))  # type: ignore[arg-type]


def test_two_tasks_two_seeds_write_the_expected_records(tmp_path: Path) -> None:
    config = sweep()
    result = run_sweep(config, tmp_path, progress=False, factory=scripted)
    records = store_for(tmp_path).load().records
    assert result.total == result.ran == len(records) == 16  # 2 tasks x 2 seeds x (2 conditions + 2 baselines)
    assert {cell_key(r) for r in records} == {c.key for c in cells(config)}
    model = [r for r in records if r["model"] == MODEL]
    assert len(model) == 8
    for record in model:
        assert record["raw_output"] == REPLY and record["backend"] == "scripted"
        assert record["success"] is False and record["valid_plan"] is False and record["reason"] == "no_valid_plan"
        assert record["prompt_tokens"] > 100 and record["completion_tokens"] == len(REPLY.split())
        assert all(record[k] is not None for k in PROVENANCE) and len(record["prompt_hash"]) == 16
        assert (tmp_path / record["transcript"]).is_file()
    # the cot prompt shows the example's reasoning, the no_cot one does not: different prompt prefixes
    hashes = {c: {r["prompt_hash"] for r in model if r["condition"] == c and r["task"] == "rotate"}
              for c in ("cot", "no_cot")}
    assert len(hashes["cot"]) == len(hashes["no_cot"]) == 1 and hashes["cot"] != hashes["no_cot"]
    baselines = [r for r in records if r["model"] in ("oracle", "perfect-text")]
    assert all(r["success"] and r["condition"] == "-" for r in baselines)


def test_model_episodes_run_grouped_by_shared_example_then_condition(tmp_path: Path) -> None:
    backends: list[ScriptedBackend] = []

    def factory(model: str) -> ScriptedBackend:
        backends.append(scripted(model))
        return backends[-1]

    # follow_motion shows rearrange_then_restore's example (the paper's table), so the two run together
    config = sweep(models=(MODEL,), tasks=("rearrange_then_restore", "rotate", "follow_motion"))
    order = [(c.task, c.condition, c.seed) for c in cells(config)]
    assert order == [(t, c, s) for t, c in [("rearrange_then_restore", "cot"), ("follow_motion", "cot"),
                                            ("rearrange_then_restore", "no_cot"), ("follow_motion", "no_cot"),
                                            ("rotate", "cot"), ("rotate", "no_cot")] for s in (0, 1)]
    run_sweep(config, tmp_path, progress=False, factory=factory)
    assert len(backends) == 1  # the model is loaded once for the whole sweep
    users = [r.messages[-1].content for r in backends[0].requests]
    shared = [common_prefix_length(a, b) for a, b in itertools.pairwise(users)]
    example = users[0].index("\nINPUT\n")  # the example block ends where the episode begins
    # within a task and condition, and across tasks of one example, the whole example block is shared
    assert all(n > example for n in shared[:3])
    assert shared[3] < example  # cot -> no_cot: the example's answer differs, its description does not
    assert shared[3] > users[0].index("OUTPUT:")
    assert shared[7] < users[0].index("OUTPUT:")  # a different example


def test_a_second_run_skips_everything_and_writes_nothing(tmp_path: Path) -> None:
    config = sweep(models=("oracle", "random"))
    run_sweep(config, tmp_path, progress=False)
    before = (tmp_path / "records.jsonl").read_bytes()
    again = run_sweep(config, tmp_path, progress=False)
    assert again.ran == 0 and again.skipped == again.total == 8
    assert (tmp_path / "records.jsonl").read_bytes() == before


def test_two_workers_give_the_same_records_as_one(tmp_path: Path) -> None:
    one, two = tmp_path / "one", tmp_path / "two"
    run_sweep(sweep(models=("oracle", "random", "perfect-text"), workers=1), one, progress=False)
    run_sweep(sweep(models=("oracle", "random", "perfect-text"), workers=2), two, progress=False)

    def outcomes(run: Path) -> dict[tuple[str, ...], tuple[object, ...]]:
        return {cell_key(r): (r["success"], r["reason"], r["raw_output"]) for r in store_for(run).load().records}

    assert outcomes(one) == outcomes(two) and len(outcomes(one)) == 12


def test_random_baseline_writes_schema_valid_plans(tmp_path: Path) -> None:
    run_sweep(sweep(models=("random",), episodes=3), tmp_path, progress=False)
    records = store_for(tmp_path).load().records
    assert len(records) == 6 and all(r["valid_plan"] for r in records)
    assert all(r["plan"]["actions"] for r in records)


# The model answers `hold` calls, then blocks until killed: the kill lands mid-sweep however slow the machine.
HELD_SWEEP = textwrap.dedent(f"""
    import sys, threading
    from pathlib import Path
    from nlap_local.backends.scripted import ScriptedBackend
    from nlap_local.eval.run import run_sweep
    from nlap_local.eval.sweep import SweepConfig, validate

    hold = int(sys.argv[2]) if len(sys.argv) > 2 else None
    calls = 0

    def held(request):
        global calls
        calls += 1
        if hold is not None and calls > hold:
            threading.Event().wait()
        return "no plan here"

    config = validate(SweepConfig(tasks=("rotate", "visual_manipulation"), episodes=3, models=("{MODEL}",),
                                  conditions=("cot", "no_cot"), transcripts=False))
    run_sweep(config, Path(sys.argv[1]), progress=False, factory=lambda m: ScriptedBackend(held, model_id=m))
""")


def test_sigkill_mid_run_then_restart_ends_with_one_record_per_cell(tmp_path: Path) -> None:
    script = tmp_path / "held_sweep.py"
    script.write_text(HELD_SWEEP, encoding="utf-8")
    run_dir = tmp_path / "run"
    records = run_dir / "records.jsonl"
    process = subprocess.Popen([sys.executable, str(script), str(run_dir), "4"])
    try:
        wait_for(lambda: records.exists() and records.read_bytes().count(b"\n") >= 4, what="four records")
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=60) == -signal.SIGKILL
    finally:
        process.kill()
    kept = records.read_bytes()
    assert kept.count(b"\n") == 4 and kept.endswith(b"\n"), "the kill must land inside the fifth episode"
    with records.open("ab") as handle:  # what a kill inside write() would leave: a torn last line
        handle.write(b'{"task": "rotate", "level": "L1", "se')
    subprocess.run([sys.executable, str(script), str(run_dir)], check=True, timeout=300)
    loaded = store_for(run_dir).load()
    assert loaded.duplicates == 0 and loaded.torn_tail_bytes == 0
    assert len(loaded.records) == 12 and len({cell_key(r) for r in loaded.records}) == 12
    assert records.read_bytes().startswith(kept)  # nothing finished before the kill was lost or rewritten


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    command = [sys.executable, "-m", "nlap_local", "eval", "--tasks", "rotate,visual_manipulation", "--episodes",
               "40", "--model", "perfect-text", "--out", str(run_dir), "--quiet", "--no-report"]
    # A shell's background job starts with SIGINT ignored, and Python then installs no Ctrl-C handler;
    # restore the default so the sweep sees the signal as a user at a terminal would send it.
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, env={**os.environ, "NLAP_DEBUG": ""},
                               start_new_session=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    records = run_dir / "records.jsonl"
    wait_for(lambda: records.exists() and records.read_bytes().count(b"\n") >= 3, what="three records")
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C does: the whole group, workers included
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err and "resume" in err and str(run_dir) in err
    kept = store_for(run_dir).load().records
    assert 3 <= len(kept) < 80
    resumed = subprocess.run([*command[:-1], "--json"], capture_output=True, text=True, check=True, timeout=120)
    summary = json.loads(resumed.stdout)
    assert summary["skipped"] == len(kept) and summary["ran"] == 80 - len(kept)
