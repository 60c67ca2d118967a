"""The sweep tally: per-kind success and an ETA paced per kind (baselines are ~100x cheaper than models)."""

from __future__ import annotations

import pytest

from nlap_local.eval.progress import Tally


def record(success: bool, seconds: float, tokens: int = 0) -> dict[str, object]:
    return {"success": success, "completion_tokens": tokens,
            "seconds": {"total": seconds, "prefill": seconds / 4 if tokens else 0.0,
                        "decode": 3 * seconds / 4 if tokens else 0.0}}


def test_eta_paces_each_kind_on_its_own() -> None:
    tally = Tally(total=14, done=2, todo_by_kind={"baseline": 4, "model": 8})
    tally.add(record(True, 0.1), "baseline")
    assert tally.eta() is None  # no model episode yet: no honest estimate
    tally.add(record(False, 10.0, tokens=200), "model")
    tally.add(record(False, 14.0, tokens=400), "model")
    # 3 baselines left at 0.1 s, 6 model episodes left at 12 s
    assert tally.eta() == pytest.approx(3 * 0.1 + 6 * 12.0)
    assert tally.done == 5 and tally.tokens_per_second == pytest.approx(600 / 24.0)
    assert tally.success_text() == "baseline 100 % of 1, model 0 % of 2"
    assert "5/14 episodes" in tally.line()


def test_with_k_in_flight_model_episodes_overlap_in_the_eta_and_speed() -> None:
    tally = Tally(total=10, done=0, todo_by_kind={"baseline": 2, "model": 8}, parallel=4)
    tally.add(record(True, 0.1), "baseline")
    tally.add(record(False, 12.0, tokens=300), "model")
    tally.add(record(False, 12.0, tokens=300), "model")
    # each model record spent 12 s in flight beside 3 others: 3 s of wall each
    assert tally.eta() == pytest.approx(1 * 0.1 + 6 * 3.0)
    assert tally.tokens_per_second == pytest.approx(600 / 6.0)
