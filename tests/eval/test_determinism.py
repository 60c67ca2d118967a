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
    assert record_differences([base], [other]) == ["rotate/L1/0/m/cot/ground_truth/kit: plan.actions[0].rotation: 90 != 45"]
    assert record_differences([base], []) == ["rotate/L1/0/m/cot/ground_truth/kit: only in the first run"]


def write_run(run: Path, records: list[dict[str, object]], transcripts: dict[str, dict[str, object]]) -> None:
    store = RecordStore(run / "records.jsonl")
    for record in records:
        store.append(record)
    for name, document in transcripts.items():
        (run / name).parent.mkdir(parents=True, exist_ok=True)
        (run / name).write_text(json.dumps(document), encoding="utf-8")


def cell(seed: int) -> dict[str, object]:
    name = f"transcripts/m/cot/ground_truth/rotate-L1-seed{seed}.json"
    return {"task": "rotate", "level": "L1", "seed": seed, "model": "m", "condition": "cot",
            "describer": "ground_truth", "raw_output": "x", "transcript": name}


def test_a_transcript_lost_from_one_run_is_a_difference(tmp_path: Path) -> None:
    records = [cell(0), cell(1)]
    names = [str(r["transcript"]) for r in records]
    document = {"plan": {"raw_text": "x"}, "prefill_seconds": 0.5}
    write_run(tmp_path / "a", records, {name: document for name in names})
    write_run(tmp_path / "b", records, {names[0]: {**document, "prefill_seconds": 0.9}})
    assert run_differences(tmp_path / "a", tmp_path / "b") == [f"{names[1]}: transcript only in the first run"]
    assert run_differences(tmp_path / "b", tmp_path / "a") == [f"{names[1]}: transcript only in the second run"]
    write_run(tmp_path / "c", records, {names[0]: document})
    assert run_differences(tmp_path / "b", tmp_path / "c") == [
        f"{names[1]}: transcript named by a record but missing from both runs"]


def test_a_record_and_a_stray_transcript_in_one_run_only_are_differences(tmp_path: Path) -> None:
    kept, dropped = cell(0), cell(1)
    document = {"plan": {"raw_text": "x"}}
    write_run(tmp_path / "a", [kept, dropped], {str(kept["transcript"]): document,
                                                str(dropped["transcript"]): document})
    write_run(tmp_path / "b", [kept], {str(kept["transcript"]): document})
    assert run_differences(tmp_path / "a", tmp_path / "b") == [
        "rotate/L1/1/m/cot/ground_truth/kit: only in the first run",
        f"{dropped['transcript']}: transcript only in the first run"]
    # a transcript on disk that no record names (the process died before writing its record) still counts
    write_run(tmp_path / "c", [kept], {str(kept["transcript"]): document, str(dropped["transcript"]): document})
    assert run_differences(tmp_path / "b", tmp_path / "c") == [
        f"{dropped['transcript']}: transcript only in the second run"]
