"""A sweep's ETA before it starts: only the cells not yet recorded, at the run's own pace where it has one,
else at a measured pace, each pace with its source; `nlap eval --dry-run` prints it and runs nothing."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.eval.estimate import BASELINE, BASELINE_MEASURED, MEASURED, Pacer, clock, plan_for
from nlap_local.eval.run import plan_sweep, run_sweep, store_for
from nlap_local.eval.sweep import SweepConfig, cells, validate

MODEL = "smollm2-135m-instruct-q4_1"  # a catalog id; the sweeps below answer for it with a script
QWEN = "qwen2.5-coder-0.5b-instruct-q4_k_m"


def scripted(model: str) -> ScriptedBackend:
    return ScriptedBackend(lambda request: "I am not sure.", model_id=model)


def sweep(**overrides: object) -> SweepConfig:
    fields: dict[str, object] = {"tasks": ("rotate", "visual_manipulation"), "episodes": 1,
                                 "models": (MODEL, "oracle"), "conditions": ("cot", "no_cot"), "workers": 1}
    return validate(SweepConfig(**{**fields, **overrides}))  # type: ignore[arg-type]


def model_record(condition: str, seconds: float, parallel: int = 8, model: str = QWEN, seed: int = 0,
                 reason: str = "no_valid_plan") -> dict[str, object]:
    return {"task": "rotate", "level": "L1", "seed": seed, "model": model, "condition": condition,
            "describer": "ground_truth", "bench": "kit", "parallel": parallel, "reason": reason,
            "seconds": {"total": seconds}}


def test_a_resumed_sweep_counts_only_missing_cells_at_this_runs_own_pace(tmp_path: Path) -> None:
    run_sweep(sweep(), tmp_path, progress=False, factory=scripted)
    records = store_for(tmp_path).load().records
    bigger = sweep(episodes=3)
    plan = plan_sweep(bigger, tmp_path)
    assert (plan.total, plan.done, plan.left) == (len(cells(bigger)), len(records), len(cells(bigger)) - len(records))
    assert plan.todo == {(MODEL, "cot"): 4, (MODEL, "no_cot"): 4, BASELINE: 4}  # 2 tasks x 2 new seeds each
    for condition in ("cot", "no_cot"):
        own = [r["seconds"]["total"] for r in records if r["condition"] == condition]
        pace = plan.paces[(MODEL, condition)]
        assert pace is not None and pace.this_run and pace.source == "this run's 2 episodes"
        assert pace.seconds == pytest.approx(sum(own) / len(own))
    assert plan.seconds == pytest.approx(sum(n * p.seconds for k, n in plan.todo.items() if (p := plan.paces[k])))
    assert plan.lines()[0].startswith(f"{plan.left} of {plan.total} episodes to run ({plan.done} already done); ETA")
    assert plan_sweep(sweep(), tmp_path).lines() == [f"all {len(records)} episodes of the sweep are recorded: "
                                                     "nothing to run"]


def test_without_records_a_model_runs_at_its_measured_pace_and_says_so() -> None:
    config = sweep(models=(QWEN, "oracle", "perfect-text"), parallel=8, workers=2)
    plan = plan_for(Pacer(config), len(cells(config)), cells(config))
    measured = MEASURED[(QWEN, 8)]
    assert plan.paces[(QWEN, "cot")] == plan.paces[(QWEN, "no_cot")] == measured and not measured.this_run
    assert plan.seconds == pytest.approx(4 * measured.seconds + 4 * plan.paces[BASELINE].seconds)  # type: ignore[union-attr]
    assert any(measured.source in line and "K = 8" in line for line in plan.lines())
    # no measurement of this model at K = 3: no ETA rather than a made-up one
    other = sweep(models=(QWEN,), parallel=3)
    unknown = plan_for(Pacer(other), len(cells(other)), cells(other))
    assert unknown.seconds is None and "ETA unknown" in unknown.lines()[0]
    assert "no pace yet" in unknown.lines()[1]


def test_fewer_than_k_own_episodes_give_way_to_the_measured_pace() -> None:
    config = sweep(models=(QWEN,), parallel=8)
    # the first to finish of 8 started together are the shortest: 7 of them do not yet pace the rest
    few = Pacer(config, [model_record("cot", 24.0, seed=s) for s in range(7)])
    assert few.pace((QWEN, "cot")) == MEASURED[(QWEN, 8)]
    enough = Pacer(config, [model_record("cot", 24.0 + s, seed=s) for s in range(8)])
    pace = enough.pace((QWEN, "cot"))
    assert pace is not None and pace.this_run and pace.seconds == pytest.approx(27.5 / 8)


def test_records_of_other_work_in_the_folder_do_not_pace_the_sweep() -> None:
    config = sweep(models=(QWEN,), parallel=8, conditions=("cot",))
    others = [*(model_record("cot+closed", 100.0, seed=s) for s in range(8)),  # another condition
              *(model_record("cot", 100.0, parallel=1, seed=s) for s in range(8)),  # another K
              *(model_record("cot", 100.0, model=MODEL, seed=s) for s in range(8)),  # another model
              *(model_record("cot", 0.1, seed=s, reason="backend_error") for s in range(8))]  # an outage
    assert Pacer(config, others).pace((QWEN, "cot")) == MEASURED[(QWEN, 8)]


def test_a_server_model_has_no_measured_pace() -> None:
    config = sweep(models=(QWEN,), parallel=8, backend="openai_http")
    assert Pacer(config).pace((QWEN, "cot")) is None


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=180)


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = nlap("eval", "--tasks", "rotate", "--episodes", "2", "--model", QWEN, "--model", "oracle",
                "--parallel", "8", "--out", str(out), "--dry-run")
    assert done.returncode == 0, done.stderr
    assert not out.exists()
    lines = done.stdout.splitlines()
    measured = MEASURED[(QWEN, 8)]
    eta = clock(4 * measured.seconds + 2 * BASELINE_MEASURED[2].seconds)  # 2 workers, the default
    assert lines[0] == f"eval: 6 of 6 episodes to run; ETA {eta}, at these paces:"
    assert f"eval:   2 x {QWEN} cot (K = 8): {measured.seconds:.3g} s each ({measured.source})" in lines
    as_json = json.loads(nlap("eval", "--tasks", "rotate", "--episodes", "2", "--model", QWEN, "--parallel", "8",
                              "--out", str(out), "--dry-run", "--json").stdout)
    assert as_json["todo"] == 4 and as_json["eta_seconds"] == pytest.approx(4 * measured.seconds)
    assert {p["condition"]: p["this_run"] for p in as_json["parts"]} == {"cot": False, "no_cot": False}


def test_a_sweep_prints_its_plan_before_its_first_episode(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = sweep()
    expected = plan_sweep(config, tmp_path)
    before_first: list[str] = []
    result = run_sweep(config, tmp_path, progress=False, factory=scripted,
                       on_record=lambda r: before_first.append(capsys.readouterr().err))
    assert "".join(f"eval: {line}\n" for line in expected.lines()) in before_first[0]
    assert result.planned_seconds == pytest.approx(expected.seconds)
