"""The perfect-text baseline: the privileged oracle's plan written in LLM space, as a model of each policy would write it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from nlap_local.env.actions import SWEEP, Action
from nlap_local.perception.space import (
    rotation_to_yaw_delta,
    space_to_table,
    table_to_llm_point,
    table_to_space,
    yaw_delta_to_rotation,
)
from nlap_local.policy.nlap import WrittenPlan
from nlap_local.policy.plan_rules import table_pictures

if TYPE_CHECKING:
    from nlap_local.env.privileged import Privileged
    from nlap_local.env.source import EpisodeSource
    from nlap_local.perception.description import EpisodeDescription

PERFECT_REASONING = ("This plan is the privileged oracle's, written in the description's coordinates.",)
PLANS = ("oracle", "described")  # the oracle's own points, or picks and places at described centres
SNAP = 120  # LLM units (~6 cm): an oracle place point this close to a described centre is written as it


@dataclass(frozen=True)
class OraclePlan:
    """The oracle's actions in LLM space and whether the oracle itself succeeded on its scratch copy."""

    actions: tuple[dict[str, Any], ...]
    oracle_success: bool
    oracle_reason: str


def space_point(x: float, y: float) -> dict[str, int]:
    """A table point as the integer, in-range LLM point a model would write (the inverse of the mapping)."""
    sx, sy = table_to_llm_point(x, y)
    return {"x": sx, "y": sy}


def oracle_plan(privileged: Privileged, description: EpisodeDescription, primitive: str) -> OraclePlan:
    """The privileged oracle's solution (found on a scratch copy) with each action written in LLM space.

    The target id of an action is the described object with the segmentation id the oracle meant (what the
    suction touches, or what the push moved most); an undescribed one gets the nearest described object.
    """
    segm_to_id = {s: i for i, s in description.id_to_segm.items()}
    run = privileged.oracle_run()
    out = tuple(_write(step.action, segm_to_id.get(step.target, _nearest_id(description, step.action)), primitive)
                for step in run.actions)
    return OraclePlan(out, run.success, run.reason)


def _nearest_id(description: EpisodeDescription, action: Action) -> int:
    start = table_to_space(action.start.x, action.start.y)
    objects = [o for o in description.environment.objects if o.position is not None]
    if not objects:
        return description.scene_ids[0] if description.scene_ids else 0
    best = min(objects, key=lambda o: math.dist(start, (o.position.x, o.position.y)))  # type: ignore[union-attr]
    return best.id


def _write(action: Action, target: int, primitive: str) -> dict[str, Any]:
    return {"action_type": primitive, "target_object_id": target,
            "rotation": yaw_delta_to_rotation(action.end.yaw - action.start.yaw) if primitive != SWEEP else 0,
            "from": space_point(action.start.x, action.start.y), "to": space_point(action.end.x, action.end.y)}


def described_plan(plan: OraclePlan, description: EpisodeDescription) -> OraclePlan:
    """The oracle's plan rewritten in the numbers a model can read: picks at the target's described
    centre (or where the plan last put it), places at the nearest described centre within SNAP.

    This is what a model copying the description would write; sweeps keep the oracle's points (their
    start lies behind the object, not on it). The oracle's place point is first moved by the change of
    grasp point (turned by the action's rotation), so that the snap looks for the described position the
    picked point is meant to reach. Whether the plan still solves the episode is for the caller to run.
    """
    if description.environment.objects and plan.actions and plan.actions[0]["action_type"] == SWEEP:
        return plan
    centres = {o.id: o.position for o in description.environment.objects if o.position is not None}
    candidates = [(p.x, p.y) for p in centres.values()]
    candidates += [(o.position.x, o.position.y) for image in description.prompt_images for o in image.objects
                   if o.position is not None]
    last: dict[int, dict[str, int]] = {}
    out = []
    for action in plan.actions:
        target = action["target_object_id"]
        start = last.get(target) or (_xy(centres[target]) if target in centres else action["from"])
        end = _regrasped(action, start)
        near = min(candidates, key=lambda c: math.dist(c, (end["x"], end["y"])), default=None)
        if near is not None and math.dist(near, (end["x"], end["y"])) <= SNAP:
            end = {"x": near[0], "y": near[1]}
        last[target] = end
        out.append({**action, "from": start, "to": end})
    return OraclePlan(tuple(out), plan.oracle_success, plan.oracle_reason)


def _regrasped(action: dict[str, Any], grasp: dict[str, int]) -> dict[str, int]:
    """The place point that lands the object as the oracle's action does when it is picked at `grasp`
    instead (the object turns about the tool, so the grasp offset turns with it); in LLM space."""
    pick = space_to_table(action["from"]["x"], action["from"]["y"])
    new_pick = space_to_table(grasp["x"], grasp["y"])
    place = space_to_table(action["to"]["x"], action["to"]["y"])
    yaw = rotation_to_yaw_delta(action["rotation"])
    dx, dy = new_pick[0] - pick[0], new_pick[1] - pick[1]
    c, s = math.cos(yaw), math.sin(yaw)
    return space_point(place[0] + c * dx - s * dy, place[1] + s * dx + c * dy)


def _xy(point: Any) -> dict[str, int]:
    return {"x": int(point.x), "y": int(point.y)}


def truth_table(description: EpisodeDescription) -> dict[str, Any]:
    """The matching table the benchmark's labels give (the perfect-text answer and the examples'): each
    picture's objects -> the scene object with the same episode key, null where there is none. Needs a
    description by a privileged describer (its `id_to_key`)."""
    scene: dict[str, int] = {}
    for obj in description.environment.objects:
        key = description.id_to_key.get(obj.id)
        if key is not None:
            scene.setdefault(key, obj.id)

    def match(object_id: int) -> int | None:
        key = description.id_to_key.get(object_id)
        return scene.get(key) if key is not None else None

    images = {image.name: image for image in description.prompt_images}
    table: dict[str, Any] = {}
    for picture in table_pictures(description):
        objects = images[picture.name].objects
        table[picture.name] = match(objects[0].id) if picture.ids is None else {str(o.id): match(o.id) for o in objects}
    return table


def perfect_plan(privileged: Privileged, description: EpisodeDescription, primitive: str,
                 plan: str = "oracle") -> tuple[WrittenPlan, bool]:
    """The perfect text's plan for an episode (`plan` "described": at the described centres) and whether the
    oracle itself solved it."""
    oracle = oracle_plan(privileged, description, primitive)
    if plan == "described":
        oracle = described_plan(oracle, description)
    return WrittenPlan(oracle.actions, PERFECT_REASONING, truth_table(description)), oracle.oracle_success


def solves(bench: EpisodeSource, task: str, level: str, seed: int, actions: tuple[dict[str, Any], ...],
           id_to_segm: dict[int, int]) -> bool:
    """Whether `actions` (plan JSON, LLM space) solve a fresh episode through the planner's executor."""
    from nlap_local.eval.audit import actuator
    from nlap_local.policy.parse import ParsedPlan, action_from_dict

    with bench.open(task, level, seed) as episode:
        plan = ParsedPlan((), tuple(action_from_dict(a) for a in actions))
        return actuator(episode).execute(plan, id_to_segm).success
