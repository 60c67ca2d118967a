"""Two runs of the same sweep, in two processes with different hash seeds, write the same records and
transcripts field by field except for timings (scripted model, oracle, random and perfect-text)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from nlap_local.eval.recdiff import record_differences, run_differences
from nlap_local.eval.store import RecordStore

SWEEP = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from nlap_local.backends.scripted import ScriptedBackend
    from nlap_local.eval.run import run_sweep
    from nlap_local.eval.sweep import SweepConfig, validate

    def reply(request):  # a plan that moves the scene's first object: execution runs every time
        items = json.loads(request.constraint.schema_json)["properties"]["actions"]["items"]["properties"]
        action = {"action_type": items["action_type"]["enum"][0],
                  "target_object_id": (items["target_object_id"].get("enum") or [0])[0],
                  "rotation": 0, "from": {"x": 1024, "y": 600}, "to": {"x": 900, "y": 480}}
        return json.dumps({"reasoning": ["Move the first object."], "actions": [action]})

    if __name__ == "__main__":  # baselines run in forkserver workers
        config = validate(SweepConfig(tasks=("rotate", "visual_manipulation", "sweep_without_exceeding"),
                                      episodes=2, models=("smollm2-135m-instruct-q4_1", "oracle", "random",
                                      "perfect-text"), conditions=("cot", "no_cot"), workers=2))
        run_sweep(config, Path(sys.argv[1]), progress=False,
                  factory=lambda model: ScriptedBackend(reply, model_id=model))
""")


def test_scripted_and_baseline_sweeps_are_identical_but_for_timings(tmp_path: Path) -> None:
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP, encoding="utf-8")
    runs = [tmp_path / "a", tmp_path / "b"]
    for run, hash_seed in zip(runs, ("1", "2"), strict=True):
        subprocess.run([sys.executable, str(script), str(run)], check=True, timeout=300,
                       env={**os.environ, "PYTHONHASHSEED": hash_seed})
    records = RecordStore(runs[0] / "records.jsonl").load().records
    assert len(records) == 30  # 3 tasks x 2 seeds x (2 conditions + 3 baselines)
    assert sum(bool(r.get("transcript")) for r in records) == 24 and any(r["steps"] for r in records)
    assert run_differences(*runs) == []
    # the records did differ in their timings: the comparison ignored them, it did not miss them
    timed = RecordStore(runs[1] / "records.jsonl").load().records
    assert record_differences(records, timed, ignore=()) != []


def test_a_difference_is_named_by_cell_and_field(tmp_path: Path) -> None:
    base = {"task": "rotate", "level": "L1", "seed": 0, "model": "m", "condition": "cot", "describer": "ground_truth",
            "raw_output": "x", "plan": {"actions": [{"rotation": 90}]}, "seconds": {"total": 1.0}}
    other = json.loads(json.dumps(base))
    other["plan"]["actions"][0]["rotation"] = 45
    other["seconds"]["total"] = 2.0
    assert record_differences([base], [other]) == ["rotate/L1/0/m/cot/ground_truth: plan.actions[0].rotation: 90 != 45"]
    assert record_differences([base], []) == ["rotate/L1/0/m/cot/ground_truth: only in the first run"]
