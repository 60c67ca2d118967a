"""Which planner a condition gets (NLaP's or code as policies'), and the context window its prompts need."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from nlap_local.policy.planner import Planner, PlannerConfig
from nlap_local.policy.prompts import load_condition

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend


def make_planner(backend: Backend, config: PlannerConfig | None = None) -> Planner:
    """The planner of the config's condition: NLaP's, or code as policies' for a `policy = "cap"` condition."""
    config = config or PlannerConfig()
    if load_condition(config.condition).policy == "cap":
        from nlap_local.policy.cap.planner import CapPlanner

        return CapPlanner(backend, config)
    return Planner(backend, config)


def context_window(conditions: Sequence[str]) -> int | None:
    """The context window a local backend needs for these conditions (None: the default 4096 will do): a
    closed loop's conversation grows every round, a program's prompt carries the API's reference."""
    from nlap_local.policy import closed_loop
    from nlap_local.policy.cap import planner as cap

    needs = [closed_loop.CONTEXT if c.loop == "closed" else cap.CONTEXT if c.policy == "cap" else 0
             for c in map(load_condition, conditions)]
    return max(needs, default=0) or None
