"""Policies: how a condition turns an episode into actions (open-loop NLaP, the closed loop, code as policies),
chosen once from the condition, and the context window their prompts need."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from nlap_local.policy.nlap import Planner, PlannerConfig, WrittenPlan
from nlap_local.policy.prompts import load_condition
from nlap_local.policy.protocol import Policy, PolicyRun, PolicySteps

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.description import EpisodeDescription
    from nlap_local.policy.execute import Actuator

class OpenLoop:
    """The paper's protocol: one answer plans every action, run in order (NLaP, or code as policies' program)."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner

    def steps(self, view: EpisodeView, description: EpisodeDescription, actuator: Actuator,
              redescribe: Callable[[], EpisodeDescription]) -> PolicySteps:
        prompt = self.planner.render(description, view.facts)
        clock = time.perf_counter()
        answers = yield self.planner, self.planner.requests(prompt)
        result = self.planner.finish_all(prompt, answers, time.perf_counter() - clock)
        seconds = {"plan": time.perf_counter() - clock}
        clock = time.perf_counter()
        outcome = actuator.execute(result.plan, description.id_to_segm)
        seconds["execute"] = time.perf_counter() - clock
        return PolicyRun(result, outcome, (), seconds)

    def perfect_backend(self, plan: WrittenPlan, description: EpisodeDescription, view: EpisodeView,
                        model_id: str) -> Backend:
        from nlap_local.backends.scripted import ScriptedBackend

        text = self.planner.write(plan, self.planner.rules(description, view.facts, view.facts.step_budget))
        return ScriptedBackend([text], model_id=model_id, cycle=True)  # as often as it is asked (samples)


def make_policy(config: PlannerConfig | None = None, backend: Backend | None = None) -> Policy:
    """The policy of the config's condition: code as policies' program for a `policy = "cap"` condition, the
    closed loop for `loop = "closed"`, else open-loop NLaP (a backend of None: a policy that only writes)."""
    config = config or PlannerConfig()
    condition = load_condition(config.condition)
    if condition.policy == "cap":
        from nlap_local.policy.cap.planner import CapPlanner

        return OpenLoop(CapPlanner(backend, config))
    if condition.loop == "closed":
        from nlap_local.policy.closed_loop import ClosedLoop

        return ClosedLoop(Planner(backend, config))
    return OpenLoop(Planner(backend, config))


def context_window(conditions: Sequence[str]) -> int | None:
    """The context window a local backend needs for these conditions (None: the default 4096 will do): a
    closed loop's conversation grows every round, a program's prompt carries the API's reference."""
    from nlap_local.policy import closed_loop
    from nlap_local.policy.cap import planner as cap

    needs = [closed_loop.CONTEXT if c.loop == "closed" else cap.CONTEXT if c.policy == "cap" else 0
             for c in map(load_condition, conditions)]
    return max(needs, default=0) or None
