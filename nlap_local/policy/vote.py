"""Self-consistency (ours, not the paper's): several sampled plans, the most frequent one wins."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from nlap_local.policy.parse import ParsedPlan, SpacePoint

# Points count as the same when they round to the same cell of this grid (LLM units, ~1.5 cm): anchored
# points agree exactly, free ones written from the same described centre within a few units.
VOTE_GRID = 32

PlanKey = tuple[tuple[str, int, tuple[int, int], tuple[int, int]], ...]


def plan_key(plan: ParsedPlan) -> PlanKey | None:
    """What a vote compares: the sequence of action types, target ids and (rounded) points; None if invalid."""
    if not plan.valid:
        return None
    return tuple((a.action_type, a.target_object_id, _cell(a.start), _cell(a.end)) for a in plan.actions)


def _cell(point: SpacePoint) -> tuple[int, int]:
    return round(point.x / VOTE_GRID), round(point.y / VOTE_GRID)


@dataclass(frozen=True)
class Vote:
    """Which sample won, with how many votes, of how many valid plans among all samples."""

    winner: int
    votes: int
    valid: int
    samples: int
    distinct: int

    def to_dict(self) -> dict[str, int]:
        return {"winner": self.winner, "votes": self.votes, "valid": self.valid, "samples": self.samples,
                "distinct": self.distinct}


def vote(plans: Sequence[ParsedPlan]) -> Vote:
    """The most frequent valid plan (ties: the earliest sample); sample 0 when no plan is valid."""
    keys = [plan_key(p) for p in plans]
    counts = Counter(k for k in keys if k is not None)
    if not counts:
        return Vote(0, 0, 0, len(plans), 0)
    best = max(counts.values())
    winner = next(i for i, k in enumerate(keys) if k is not None and counts[k] == best)
    return Vote(winner, best, sum(counts.values()), len(plans), len(counts))
