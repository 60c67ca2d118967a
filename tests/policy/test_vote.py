"""Self-consistency's vote, exactly: the grid cells a plan is compared by and every count of the result."""

from __future__ import annotations

from nlap_local.policy.parse import ParsedPlan, PlannedAction, SpacePoint
from nlap_local.policy.vote import VOTE_GRID, Vote, plan_key, vote


def plan(target: int, start: tuple[float, float], end: tuple[float, float], kind: str = "pick_and_place") -> ParsedPlan:
    return ParsedPlan((), (PlannedAction(kind, target, 0.0, SpacePoint(*start), SpacePoint(*end)),))


def test_a_plan_key_is_types_ids_and_the_rounded_grid_cells_of_both_points() -> None:
    assert VOTE_GRID == 32
    assert plan_key(plan(3, (100, 300), (1000, 47), "sweep")) == (("sweep", 3, (3, 9), (31, 1)),)
    assert plan_key(plan(3, (47.9, 48.1), (0, 1024))) == (("pick_and_place", 3, (1, 2), (0, 32)),)
    assert plan_key(ParsedPlan((), (), "broken")) is None
    assert plan_key(ParsedPlan((), ())) is None  # no actions: not a valid plan


def test_the_vote_reports_its_winner_and_every_count() -> None:
    a, b = plan(1, (100, 300), (600, 300)), plan(2, (100, 300), (600, 300))
    near_a = plan(1, (101, 301), (599, 302))  # the same cells as a
    invalid = ParsedPlan((), (), "broken")
    assert vote([b, a, invalid, near_a, b, a]) == Vote(winner=1, votes=3, valid=5, samples=6, distinct=2)
    assert vote([invalid, b, a]) == Vote(winner=1, votes=1, valid=2, samples=3, distinct=2)
    assert vote([invalid, invalid]) == Vote(0, 0, 0, 2, 0)
    assert vote([a]).to_dict() == {"winner": 0, "votes": 1, "valid": 1, "samples": 1, "distinct": 1}
