"""One episode end to end: sample, build, describe, plan, execute; with a transcript and optional frames."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from nlap_local.policy.execute import Outcome, StepRecord, execute
from nlap_local.policy.planner import Planner, PlannerConfig, PlanResult, reasoning_mode

if TYPE_CHECKING:
    import numpy as np

    from nlap_local.backends.protocol import Backend


@dataclass(frozen=True)
class EpisodeRun:
    """Everything one episode produced; `frames` are top views before and after each action (if asked)."""

    task: str
    level: str
    seed: int
    description: str
    result: PlanResult
    outcome: Outcome
    seconds: dict[str, float]
    oracle_success: bool | None = None  # perfect-text runs: whether the oracle itself succeeded
    frames: tuple[np.ndarray, ...] = field(default=(), repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The JSON transcript."""
        return {"task": self.task, "level": self.level, "seed": self.seed,
                "prompt": {"system": self.result.prompt.system, "user": self.result.prompt.user},
                "plan": self.result.to_dict(), "outcome": self.outcome.to_dict(),
                "seconds": {k: round(v, 3) for k, v in self.seconds.items()}, "oracle_success": self.oracle_success}


def run_episode(task_id: str, level: str | None, seed: int, backend: Backend | None,
                config: PlannerConfig | None = None, *, describer: str = "ground_truth",
                frames: bool = False, perfect: str = "oracle") -> EpisodeRun:
    """Run one episode. `backend` None plans with the perfect-text backend: the oracle's plan as JSON
    (`perfect` "oracle"), or that plan rewritten with the described centres (`perfect` "described")."""
    from nlap_local.perception import describe
    from nlap_local.policy.perfect import described_plan, oracle_plan, perfect_backend
    from nlap_local.tasks import get_task

    task = get_task(task_id)
    level = level or task.levels[0]
    spec = task.sample(seed, level)
    seconds: dict[str, float] = {}
    clock = time.perf_counter()
    with task.build(spec) as episode:
        description = describe(episode, describer)
        seconds["describe"] = time.perf_counter() - clock
        oracle_success = None
        planner = Planner(backend, config) if backend is not None else None
        if planner is None:
            mode = reasoning_mode(config or PlannerConfig())
            oracle = oracle_plan(task, spec, description)
            oracle_success = oracle.oracle_success
            if perfect == "described":
                oracle = described_plan(oracle, description)
            planner = Planner(perfect_backend(oracle, mode), config)
        clock = time.perf_counter()
        result = planner.plan(description, task.id, spec.step_budget)
        seconds["plan"] = time.perf_counter() - clock
        shots = [_top(episode)] if frames else []

        def shoot(_: StepRecord) -> None:
            shots.append(_top(episode))

        clock = time.perf_counter()
        outcome = execute(episode, result.plan, description.id_to_body, shoot if frames else None)
        seconds["execute"] = time.perf_counter() - clock
    return EpisodeRun(task.id, level, seed, description.to_text(), result, outcome, seconds, oracle_success,
                      tuple(shots))


def _top(episode: Any) -> Any:
    return episode.world.render("top").rgb
