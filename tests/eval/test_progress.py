"""The sweep tally: per-kind success, and an ETA paced per model and condition that takes in each record."""

from __future__ import annotations

import pytest

from nlap_local.eval.estimate import BASELINE, Pacer
from nlap_local.eval.progress import Tally
from nlap_local.eval.sweep import SweepConfig

MODEL = "smollm2-135m-instruct-q4_1"


def record(model: str, condition: str, success: bool, seconds: float, tokens: int = 0) -> dict[str, object]:
    return {"model": model, "condition": condition, "success": success, "completion_tokens": tokens,
            "seconds": {"total": seconds, "prefill": seconds / 4 if tokens else 0.0,
                        "decode": 3 * seconds / 4 if tokens else 0.0}}


def tally(todo: dict[tuple[str, str], int], parallel: int = 1, workers: int = 1, done: int = 0) -> Tally:
    config = SweepConfig(models=(MODEL, "oracle"), conditions=("cot", "no_cot"), parallel=parallel,
                         workers=workers, backend="transformers")  # no measured pace: only this run's own
    return Tally(total=done + sum(todo.values()), done=done, todo=todo, pacer=Pacer(config))


def test_eta_paces_each_kind_on_its_own() -> None:
    t = tally({BASELINE: 4, (MODEL, "cot"): 8}, done=2)
    t.add(record("oracle", "-", True, 0.1))
    assert t.eta() is None and t.eta_text() == "?"  # no model episode yet: no honest estimate
    t.add(record(MODEL, "cot", False, 10.0, tokens=200))
    t.add(record(MODEL, "cot", False, 14.0, tokens=400))
    # 3 baselines left at 0.1 s, 6 model episodes left at 12 s
    assert t.eta() == pytest.approx(3 * 0.1 + 6 * 12.0)
    assert t.done == 5 and t.tokens_per_second == pytest.approx(600 / 24.0)
    assert t.success_text() == "baseline 100 % of 1, model 0 % of 2"
    assert "5/14 episodes" in t.line() and t.eta_text() == "0:01:12"


def test_a_condition_without_episodes_yet_takes_its_models_pace_in_the_other() -> None:
    t = tally({(MODEL, "cot"): 2, (MODEL, "no_cot"): 4})
    t.add(record(MODEL, "cot", False, 10.0))
    assert t.eta() == pytest.approx(1 * 10.0 + 4 * 10.0)
    t.add(record(MODEL, "no_cot", False, 4.0))
    assert t.eta() == pytest.approx(1 * 10.0 + 3 * 4.0)  # each condition now at its own pace


def test_with_k_in_flight_model_episodes_overlap_in_the_eta_and_speed() -> None:
    t = tally({BASELINE: 2, (MODEL, "cot"): 8}, parallel=2, workers=2)
    t.add(record("oracle", "-", True, 0.1))
    t.add(record("oracle", "-", True, 0.1))
    t.add(record(MODEL, "cot", False, 12.0, tokens=300))
    t.add(record(MODEL, "cot", False, 12.0, tokens=300))
    # each model record spent 12 s in flight beside another: 6 s of wall each
    assert t.eta() == pytest.approx(6 * 6.0)
    assert t.tokens_per_second == pytest.approx(600 / 12.0)
