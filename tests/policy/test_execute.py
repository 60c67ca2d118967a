"""Execution and the failure taxonomy: each reason is produced by a plan crafted to meet it."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from nlap_local.perception import describe
from nlap_local.policy import execute as ex
from nlap_local.policy.parse import ParsedPlan, action_from_dict, parse_plan
from nlap_local.policy.perfect import oracle_plan, space_point
from nlap_local.tasks import get_task

TASK, SEED = "visual_manipulation", 0


@pytest.fixture
def scene() -> Iterator[tuple[Any, Any, dict[str, Any]]]:
    """A built episode, its description, and the oracle's single action (LLM space)."""
    task = get_task(TASK)
    spec = task.sample(SEED, "L1")
    with task.build(spec) as episode:
        description = describe(episode)
        oracle = oracle_plan(task, spec, description)
        assert oracle.oracle_success and len(oracle.actions) == 1
        yield episode, description, dict(oracle.actions[0])


def run(episode: Any, description: Any, *actions: dict[str, Any]) -> ex.Outcome:
    return ex.execute(episode, ParsedPlan((), tuple(action_from_dict(a) for a in actions)), description.id_to_body)


def other_object(episode: Any, description: Any, target: int) -> tuple[int, dict[str, int]]:
    """A free scene object other than the target, and a point where suction really grabs it."""
    for oid, body in description.id_to_body.items():
        key = episode.keys[body]
        if oid != target and not episode.spec.object_spec(key).fixed:
            return oid, space_point(*episode.pick_point(key))
    raise AssertionError("no other free object")


def test_the_oracle_plan_succeeds_with_no_reason(scene: Any) -> None:
    episode, description, action = scene
    outcome = run(episode, description, action)
    assert outcome.success and outcome.reason is None and outcome.steps[0].issues == ()


def test_no_valid_plan(scene: Any) -> None:
    episode, description, _ = scene
    outcome = ex.execute(episode, parse_plan("I would move the block.", None), description.id_to_body)
    assert outcome.reason == ex.NO_VALID_PLAN and not outcome.steps and episode.state.step == 0
    empty = ex.execute(episode, parse_plan('{"reasoning": ["x"], "actions": []}', None), description.id_to_body)
    assert empty.reason == ex.NO_VALID_PLAN


def test_unknown_target_id(scene: Any) -> None:
    episode, description, action = scene
    outcome = run(episode, description, {**action, "target_object_id": 99, "to": action["from"]})
    assert outcome.reason == ex.UNKNOWN_TARGET


def test_out_of_bounds_is_clipped_and_reported(scene: Any) -> None:
    episode, description, action = scene
    outcome = run(episode, description, {**action, "to": {"x": 1024, "y": 1010}})
    assert outcome.reason == ex.OUT_OF_BOUNDS
    assert outcome.steps[0].action.end.x == pytest.approx(0.25)  # clipped to the box's far edge


def test_nothing_picked(scene: Any) -> None:
    episode, description, action = scene
    taken = {(o.position.x // 100, o.position.y // 100) for o in description.environment.objects}
    empty = next({"x": x * 100 + 50, "y": y * 100 + 50} for x in range(1, 20) for y in range(1, 7)
                 if (x, y) not in taken and all(abs(x - a) > 1 or abs(y - b) > 1 for a, b in taken))
    outcome = run(episode, description, {**action, "from": empty})
    assert outcome.reason == ex.NOTHING_PICKED and not outcome.steps[0].result.executed


def test_wrong_object_moved(scene: Any) -> None:
    episode, description, action = scene
    _, grab = other_object(episode, description, action["target_object_id"])
    outcome = run(episode, description, {**action, "from": grab})
    assert outcome.reason == ex.WRONG_OBJECT and outcome.steps[0].moved


def test_step_budget_exhausted(scene: Any) -> None:
    episode, description, action = scene
    stay = {**action, "to": action["from"]}  # pick the right object and put it back: no progress
    budget = episode.spec.step_budget
    outcome = run(episode, description, *[stay] * (budget + 1))
    assert outcome.reason == ex.BUDGET_EXHAUSTED and len(outcome.steps) == budget


def test_task_check_failed(scene: Any) -> None:
    episode, description, action = scene
    outcome = run(episode, description, {**action, "to": action["from"]})
    assert outcome.reason == ex.TASK_CHECK_FAILED and outcome.steps[0].issues == ()


def test_a_disagreeing_action_type_is_recorded_not_fatal(scene: Any) -> None:
    episode, description, action = scene
    outcome = run(episode, description, {**action, "action_type": "sweep"})
    assert outcome.success and outcome.steps[0].type_mismatch


def test_every_reason_is_in_the_taxonomy() -> None:
    assert len(set(ex.REASONS)) == len(ex.REASONS) == 10
    assert {ex.PROGRAM_REJECTED, ex.PROGRAM_ERROR} <= set(ex.REASONS)  # code as policies' own two
