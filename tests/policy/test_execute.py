"""Execution and the failure taxonomy: each reason is produced by a plan crafted to meet it."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from nlap_local.env.source import OpenEpisode
from nlap_local.eval.audit import actuator
from nlap_local.eval.benches import get_bench
from nlap_local.eval.perfect import oracle_plan, space_point
from nlap_local.perception import describe
from nlap_local.perception.description import EpisodeDescription
from nlap_local.policy import execute as ex
from nlap_local.policy.parse import ParsedPlan, action_from_dict, parse_plan

TASK, SEED = "visual_manipulation", 0


@dataclass(frozen=True)
class Scene:
    """An open episode, its description and the oracle's single action (LLM space)."""

    opened: OpenEpisode
    description: EpisodeDescription
    action: dict[str, Any]


@pytest.fixture
def scene() -> Iterator[Scene]:
    with get_bench("kit").open(TASK, "L1", SEED) as opened:
        description = describe(opened.view, privileged=opened.privileged)
        assert opened.privileged is not None
        oracle = oracle_plan(opened.privileged, description, opened.view.facts.primitive)
        assert oracle.oracle_success and len(oracle.actions) == 1
        yield Scene(opened, description, dict(oracle.actions[0]))


def run(scene: Scene, *actions: dict[str, Any], audited: bool = True) -> ex.Outcome:
    plan = ParsedPlan((), tuple(action_from_dict(a) for a in actions))
    acting = actuator(scene.opened) if audited else ex.Actuator(scene.opened.view)
    return acting.execute(plan, scene.description.id_to_segm)


def other_object(scene: Scene, target: int) -> tuple[int, dict[str, int]]:
    """A free scene object other than the target, and a point where suction really grabs it."""
    episode = scene.opened.privileged.episode  # type: ignore[union-attr]  # the kit's own, for a grasp point
    for oid, segm in scene.description.id_to_segm.items():
        key = episode.keys[segm]
        if oid != target and not episode.spec.object_spec(key).fixed:
            return oid, space_point(*episode.pick_point(key))
    raise AssertionError("no other free object")


def test_the_oracle_plan_succeeds_with_no_reason(scene: Any) -> None:
    action = scene.action
    outcome = run(scene, action)
    assert outcome.success and outcome.reason is None and outcome.steps[0].issues == ()


def test_no_valid_plan(scene: Any) -> None:
    acting = actuator(scene.opened)
    outcome = acting.execute(parse_plan("I would move the block.", None), scene.description.id_to_segm)
    assert outcome.reason == ex.NO_VALID_PLAN and not outcome.steps and scene.opened.view.steps_taken == 0
    empty = acting.execute(parse_plan('{"reasoning": ["x"], "actions": []}', None), scene.description.id_to_segm)
    assert empty.reason == ex.NO_VALID_PLAN


def test_unknown_target_id(scene: Any) -> None:
    action = scene.action
    outcome = run(scene, {**action, "target_object_id": 99, "to": action["from"]})
    assert outcome.reason == ex.UNKNOWN_TARGET


def test_out_of_bounds_is_clipped_and_reported(scene: Any) -> None:
    action = scene.action
    outcome = run(scene, {**action, "to": {"x": 1024, "y": 1010}})
    assert outcome.reason == ex.OUT_OF_BOUNDS
    assert outcome.steps[0].action.end.x == pytest.approx(0.25)  # clipped to the box's far edge


def test_nothing_picked(scene: Any) -> None:
    action = scene.action
    taken = {(o.position.x // 100, o.position.y // 100) for o in scene.description.environment.objects}
    empty = next({"x": x * 100 + 50, "y": y * 100 + 50} for x in range(1, 20) for y in range(1, 7)
                 if (x, y) not in taken and all(abs(x - a) > 1 or abs(y - b) > 1 for a, b in taken))
    outcome = run(scene, {**action, "from": empty})
    assert outcome.reason == ex.NOTHING_PICKED and not outcome.steps[0].result.executed


def test_wrong_object_moved(scene: Any) -> None:
    action = scene.action
    _, grab = other_object(scene, action["target_object_id"])
    outcome = run(scene, {**action, "from": grab})
    assert outcome.reason == ex.WRONG_OBJECT and outcome.steps[0].moved


def test_step_budget_exhausted(scene: Any) -> None:
    action = scene.action
    stay = {**action, "to": action["from"]}  # pick the right object and put it back: no progress
    budget = scene.opened.view.facts.step_budget
    outcome = run(scene, *[stay] * (budget + 1))
    assert outcome.reason == ex.BUDGET_EXHAUSTED and len(outcome.steps) == budget


def test_task_check_failed(scene: Any) -> None:
    action = scene.action
    outcome = run(scene, {**action, "to": action["from"]})
    assert outcome.reason == ex.TASK_CHECK_FAILED and outcome.steps[0].issues == ()


def test_a_disagreeing_action_type_is_recorded_not_fatal(scene: Any) -> None:
    action = scene.action
    outcome = run(scene, {**action, "action_type": "sweep"})
    assert outcome.success and outcome.steps[0].type_mismatch


def test_every_reason_is_in_the_taxonomy() -> None:
    assert len(set(ex.REASONS)) == len(ex.REASONS) == 10
    assert {ex.PROGRAM_REJECTED, ex.PROGRAM_ERROR} <= set(ex.REASONS)  # code as policies' own two


def test_without_the_privileged_audit_failures_fall_back_to_the_verdict(scene: Scene) -> None:
    """A bench without privileged access: a pick of empty table is what the verdict says, not nothing_picked."""
    action = scene.action
    _, grab = other_object(scene, action["target_object_id"])
    wrong = run(scene, {**action, "from": grab}, audited=False)
    assert wrong.reason == ex.TASK_CHECK_FAILED and wrong.steps[0].moved == () and wrong.steps[0].issues == ()


def test_without_the_privileged_audit_the_oracle_plan_still_succeeds(scene: Scene) -> None:
    outcome = run(scene, scene.action, audited=False)
    assert outcome.success and outcome.reason is None and scene.opened.view.steps_taken == 1
