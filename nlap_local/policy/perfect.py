"""The perfect-text ceiling: the oracle's plan written as the JSON a model would write, run end to end."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from nlap_local.env.actions import SWEEP, Action
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
from nlap_local.policy import coords
from nlap_local.policy.planner import format_output

if TYPE_CHECKING:
    from nlap_local.backends.protocol import GenerationRequest
    from nlap_local.backends.scripted import ScriptedBackend
    from nlap_local.perception.description import EpisodeDescription
    from nlap_local.policy.plan_rules import PlanRules
    from nlap_local.tasks.base import Task
    from nlap_local.tasks.episode import Episode
    from nlap_local.tasks.spec import EpisodeSpec

PERFECT_MODEL = "perfect-text"
PERFECT_REASONING = ("This plan is the privileged oracle's, written in the description's coordinates.",)


@dataclass(frozen=True)
class OraclePlan:
    """The oracle's actions in LLM space and whether the oracle itself succeeded on its scratch copy."""

    actions: tuple[dict[str, Any], ...]
    oracle_success: bool
    oracle_reason: str


def space_point(x: float, y: float) -> dict[str, int]:
    """A table point as the integer, in-range LLM point a model would write (the inverse of the mapping)."""
    sx, sy = coords.to_space_int(x, y)
    return {"x": min(max(sx, 0), SPACE_WIDTH), "y": min(max(sy, 0), SPACE_HEIGHT)}


def oracle_plan(task: Task, spec: EpisodeSpec, description: EpisodeDescription) -> OraclePlan:
    """Run the oracle on a scratch build of `spec` and write each of its actions in LLM space.

    The target id of a pick is the described object the suction probe touches; of a sweep, the described
    object the push moved most. Builds are deterministic, so the scratch world's body ids are the real ones.
    """
    body_to_id = {b: i for i, b in description.id_to_body.items()}
    out = []
    with task.build(spec) as scratch:
        while not scratch.result.done:
            action = scratch.oracle_action()
            if action is None:
                break
            body = _acted_on(scratch, action)
            out.append(_write(action, body_to_id.get(body, _nearest_id(description, action)), spec.primitive))
        return OraclePlan(tuple(out), scratch.result.success, scratch.result.reason)


def _acted_on(episode: Episode, action: Action) -> int:
    """Step `action` and return the body it was meant for."""
    from nlap_local.sim.effectors import probe

    if episode.spec.primitive != SWEEP:
        body = probe(episode.world, (action.start.x, action.start.y))[0]
        episode.step(action)
        return body
    before = episode.poses()
    episode.step(action)
    after = episode.poses()
    shift = {k: math.dist((before[k].x, before[k].y), (after[k].x, after[k].y)) for k in before}
    return episode.bodies[max(shift, key=lambda k: shift[k])]


def _nearest_id(description: EpisodeDescription, action: Action) -> int:
    start = coords.world_to_space(action.start.x, action.start.y)
    objects = [o for o in description.environment.objects if o.position is not None]
    if not objects:
        return description.scene_ids[0] if description.scene_ids else 0
    best = min(objects, key=lambda o: math.dist(start, (o.position.x, o.position.y)))  # type: ignore[union-attr]
    return best.id


def _write(action: Action, target: int, primitive: str) -> dict[str, Any]:
    return {"action_type": primitive, "target_object_id": target,
            "rotation": coords.rotation_from_yaw(action.end.yaw - action.start.yaw) if primitive != SWEEP else 0,
            "from": space_point(action.start.x, action.start.y), "to": space_point(action.end.x, action.end.y)}


SNAP = 120  # LLM units (~6 cm): an oracle place point this close to a described centre is written as it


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
    pick = coords.space_to_world(action["from"]["x"], action["from"]["y"])
    new_pick = coords.space_to_world(grasp["x"], grasp["y"])
    place = coords.space_to_world(action["to"]["x"], action["to"]["y"])
    yaw = coords.yaw_from_rotation(action["rotation"])
    dx, dy = new_pick[0] - pick[0], new_pick[1] - pick[1]
    c, s = math.cos(yaw), math.sin(yaw)
    return space_point(place[0] + c * dx - s * dy, place[1] + s * dx + c * dy)


def _xy(point: Any) -> dict[str, int]:
    return {"x": int(point.x), "y": int(point.y)}


def solves(task: Task, spec: EpisodeSpec, actions: tuple[dict[str, Any], ...], id_to_body: dict[int, int]) -> bool:
    """Whether `actions` (plan JSON, LLM space) solve a fresh build of `spec` through the planner's executor."""
    from nlap_local.policy.execute import execute
    from nlap_local.policy.parse import ParsedPlan, action_from_dict

    with task.build(spec) as episode:
        return execute(episode, ParsedPlan((), tuple(action_from_dict(a) for a in actions)), id_to_body).success


def perfect_text(plan: OraclePlan, mode: str, rules: PlanRules | None = None,
                 description: EpisodeDescription | None = None) -> str:
    """The model-shaped answer for `plan` in reasoning mode `mode`; with our modes' `rules`, the truth's
    matching table and the plan anchored to the positions those rules allow."""
    if rules is None or description is None:
        return format_output(plan.actions, PERFECT_REASONING, mode)
    from nlap_local.policy.plan_rules import anchored_plan, truth_table

    table = truth_table(description) if rules.matching != "none" else None
    return format_output(anchored_plan(plan.actions, rules, table), PERFECT_REASONING, mode, table=table,
                         matching=rules.matching, point_first=rules.anchor == "point")


def perfect_program(plan: OraclePlan) -> str:
    """The perfect text of code as policies: the oracle's plan as one literal call per action, after the
    same one-line reasoning as a comment."""
    from nlap_local.policy.cap.api import oracle_program
    from nlap_local.policy.cap.planner import program_text

    return program_text(oracle_program(plan.actions), PERFECT_REASONING)


def perfect_program_backend(plan: OraclePlan) -> ScriptedBackend:
    """A scripted backend whose one reply is `perfect_program(plan)`."""
    from nlap_local.backends.scripted import ScriptedBackend

    return ScriptedBackend([perfect_program(plan)], model_id=PERFECT_MODEL, cycle=True)


def perfect_rounds_backend(plan: OraclePlan, mode: str, description: EpisodeDescription) -> ScriptedBackend:
    """The perfect text of a closed loop: in round r (r answers already in the conversation) the oracle's
    actions from the r-th on, an empty plan once they are all done. With our modes it follows each round's
    rules (the request's staging: where objects are now) and the truth's table."""
    from nlap_local.backends.scripted import ScriptedBackend
    from nlap_local.policy.plan_rules import PlanRules, anchored_plan, truth_table

    table = truth_table(description)

    def reply(request: GenerationRequest) -> str:
        done = sum(m.role == "assistant" for m in request.messages)
        rest = plan.actions[done:]
        rules = request.constraint.staging if request.constraint is not None else None
        if not isinstance(rules, PlanRules):
            return format_output(rest, PERFECT_REASONING, mode)
        chosen = table if rules.matching != "none" else None
        return format_output(anchored_plan(rest, rules, chosen) if rest else (), PERFECT_REASONING, mode,
                             table=chosen, matching=rules.matching, point_first=rules.anchor == "point")

    return ScriptedBackend(reply, model_id=PERFECT_MODEL)


def perfect_backend(plan: OraclePlan, mode: str, rules: PlanRules | None = None,
                    description: EpisodeDescription | None = None) -> ScriptedBackend:
    """A scripted backend whose one reply is the perfect text (validated against the request's constraint)."""
    from nlap_local.backends.scripted import ScriptedBackend

    text = perfect_text(plan, mode, rules, description)
    return ScriptedBackend([text], model_id=PERFECT_MODEL, cycle=True)  # as often as it is asked (samples)
