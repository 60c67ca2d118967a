"""An episode's bookkeeping around its task's verdict, on a scripted world: poses, steps, budget, runs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import pytest

from nlap_local.env.actions import SWEEP, Action, PlanarPose, StepResult
from nlap_local.sim import effectors
from nlap_local.sim.types import SimError
from nlap_local.tasks.base import Task
from nlap_local.tasks.episode import WATCH_EVERY, Episode
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, Prompt, TablePose, Target


@dataclass
class World:
    """Body id -> (x, y, z, yaw); a primitive moves body 5 to where it was asked to place."""

    at: dict[int, tuple[float, float, float, float]]
    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = field(default_factory=list)

    def pose(self, body: int) -> SimpleNamespace:
        x, y, z, yaw = self.at[body]
        return SimpleNamespace(position=(x, y, z), yaw=yaw)


class Rules(Task):
    id = "episode_rules"
    oracle_max_steps = 1  # a budget of 3 steps
    distractor_check = "none"

    def __init__(self, watch: Any = None) -> None:
        self.watched = watch

    def watch(self, episode: Episode) -> Any:
        return self.watched


def spec(primitive: str = "pick_and_place") -> EpisodeSpec:
    block = ObjectSpec("a", "block", "red", TablePose(0.3, 0.0), (0.05, 0.05, 0.05))
    return EpisodeSpec("episode_rules", "L1", 0, primitive, 3, (block,), Prompt("", "", ()),
                       (Goal("a", (Target(0.5, 0.25),)),))


def episode(primitive: str = "pick_and_place", watch: Any = None) -> Episode:
    return Episode(Rules(watch), spec(primitive), World({5: (0.3, 0.0, 0.025, 0.5)}), {"a": 5})  # type: ignore[arg-type]


@pytest.fixture
def primitives(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, tuple[Any, ...], dict[str, Any]]]:
    """The suction and spatula primitives replaced by ones that move body 5 and record how they were called."""
    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []

    def primitive(name: str):
        def run(world: World, start: Any, end: Any, **kwargs: Any) -> SimpleNamespace:
            calls.append((name, (start, end), kwargs))
            if end == (0.0, 0.0):
                raise SimError("nothing to land on")
            world.at[5] = (end[0], end[1], 0.025, 0.5)
            return SimpleNamespace(moved_something=start != (0.9, 0.9), message="nothing picked")
        return run

    monkeypatch.setattr(effectors, "pick_and_place", primitive("pick_and_place"))
    monkeypatch.setattr(effectors, "push", primitive("push"))
    return calls


def move(x: float, y: float, pick: tuple[float, float] = (0.3, 0.0), yaw: float = 0.0) -> Action:
    return Action(PlanarPose(*pick, yaw), PlanarPose(x, y, 0.25))


def test_poses_are_each_bodys_pose_on_the_table() -> None:
    built = episode()
    assert built.poses() == {"a": TablePose(0.3, 0.0, 0.025, 0.5)}
    assert built.result == StepResult(False, False, "0 of 1 goals achieved", 0)


def test_a_step_passes_both_ends_and_yaws_and_remembers_the_poses_before(primitives) -> None:
    built = episode()
    result = built.step(move(0.4, 0.1, yaw=0.125))
    assert primitives == [("pick_and_place", ((0.3, 0.0), (0.4, 0.1)), {"pick_yaw": 0.125, "place_yaw": 0.25})]
    assert built.state.previous == {"a": TablePose(0.3, 0.0, 0.025, 0.5)}
    assert result == StepResult(False, False, "0 of 1 goals achieved", 1) == built.result
    assert built.step(move(0.5, 0.25)) == StepResult(True, False, "all goals achieved", 2)
    assert built.step(move(0.3, 0.0)) == built.result and len(primitives) == 2  # done: a no-op


def test_a_step_that_moves_nothing_says_why_and_is_not_executed(primitives) -> None:
    built = episode()
    assert built.step(move(0.4, 0.1, pick=(0.9, 0.9))) == StepResult(
        False, False, "0 of 1 goals achieved (nothing picked)", 1, executed=False)
    assert built.step(move(0.0, 0.0)) == StepResult(False, False, "0 of 1 goals achieved (nothing to land on)", 2,
                                                    executed=False)


def test_the_last_step_of_the_budget_fails_the_episode(primitives) -> None:
    built = episode()
    for step in (1, 2):
        assert built.step(move(0.4, 0.1)).done is False
        assert built.steps_left == 3 - step
    assert built.step(move(0.4, 0.1)) == StepResult(False, True, "step budget of 3 used up", 3)
    built = episode()
    built.step(move(0.4, 0.1))
    built.step(move(0.4, 0.1))
    assert built.step(move(0.5, 0.25)) == StepResult(True, False, "all goals achieved", 3)  # success on the last


def test_a_sweep_is_a_push_watched_every_few_physics_steps(primitives) -> None:
    seen: list[int] = []
    built = episode(SWEEP, watch=lambda: seen.append(1))
    built.step(move(0.4, 0.1))
    (name, ends, kwargs), = primitives
    assert (name, ends) == ("push", ((0.3, 0.0), (0.4, 0.1))) and kwargs["observer"].every == WATCH_EVERY == 10
    kwargs["observer"].callback(7)
    assert seen == [1]
    unwatched = episode(SWEEP)
    unwatched.step(move(0.4, 0.1))
    assert primitives[1][2] == {"observer": None}


def test_run_steps_until_done_and_returns_one_result_per_step(primitives) -> None:
    built = episode()
    results = built.run([move(0.4, 0.1), move(0.5, 0.25), move(0.3, 0.0)])
    assert results == [StepResult(False, False, "0 of 1 goals achieved", 1), StepResult(True, False, "all goals achieved", 2)]
    assert len(primitives) == 2
    assert episode().run([]) == []


def test_the_yaw_of_a_pose_is_the_bodys() -> None:
    built = Episode(Rules(), spec(), World({5: (0.3, 0.0, 0.025, -math.pi / 3)}), {"a": 5})  # type: ignore[arg-type]
    assert built.poses()["a"].yaw == -math.pi / 3
