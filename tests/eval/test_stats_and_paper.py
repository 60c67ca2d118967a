"""Wilson intervals against hand-computed values, and the paper's tables as published."""

from __future__ import annotations

import math

import pytest

from nlap_local.eval.paper import NOVEL_TASK, NOVEL_TASK_AVERAGE, PAPER_TASKS, PLACEMENT, PLACEMENT_AVERAGE
from nlap_local.eval.stats import mean_of_rates, wilson_interval


def test_wilson_matches_hand_computation() -> None:
    # 7/10, z = 1.96: centre = (0.7 + 0.19208) / 1.38416 = 0.644521; half = 1.96 * sqrt(0.021 + 0.0009604) / 1.38416
    low, high = wilson_interval(7, 10, z=1.96)
    assert math.isclose(low, 0.396780, abs_tol=1e-5)
    assert math.isclose(high, 0.892208, abs_tol=1e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 5), (5, 5), (0, 1), (30, 30), (1, 100)])
def test_wilson_stays_in_range_at_the_edges(k: int, n: int) -> None:
    low, high = wilson_interval(k, n)
    assert 0.0 <= low <= k / n <= high <= 1.0
    assert high - low > 0


def test_wilson_narrows_with_more_trials() -> None:
    small = wilson_interval(5, 10)
    large = wilson_interval(500, 1000)
    assert (large[1] - large[0]) < (small[1] - small[0]) / 5


def test_wilson_rejects_impossible_counts() -> None:
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_paper_tables_average_as_published() -> None:
    assert len(PLACEMENT) == 12 and len(NOVEL_TASK) == 3 and len(PAPER_TASKS) == 15
    for rows, published in ((PLACEMENT, PLACEMENT_AVERAGE), (NOVEL_TASK, NOVEL_TASK_AVERAGE)):
        for column in range(4):
            # the paper rounds its averages to whole percent
            assert abs(mean_of_rates(row.rates[column] for row in rows) - published[column]) <= 1.0
    assert "twist" not in PAPER_TASKS and "novel_adj_and_noun" not in PAPER_TASKS
