"""The action-plan JSON schema, per episode: scene ids, the 2048 x 1024 range and the step budget."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from nlap_local.env.actions import PRIMITIVES
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH

ACTION_FIELDS = ("action_type", "target_object_id", "rotation", "from", "to")
REASONING_FIELD = "reasoning"
MATCHING_FIELD = "matching"  # our matching mode's table (policy.plan_rules)
MAX_REASONING_STEPS = 8
MAX_STEP_CHARS = 200


@dataclass(frozen=True)
class PlanLimits:
    """What one episode allows: the ids an action may name and how many actions fit the budget."""

    scene_ids: tuple[int, ...]
    step_budget: int
    min_actions: int = 1  # 0: an empty plan says the task is done (closed loop's later rounds)


def _point(strict: bool) -> dict[str, Any]:
    x: dict[str, Any] = {"type": "integer", "minimum": 0, "maximum": SPACE_WIDTH} if strict else {"type": "number"}
    y: dict[str, Any] = {"type": "integer", "minimum": 0, "maximum": SPACE_HEIGHT} if strict else {"type": "number"}
    return {"type": "object", "properties": {"x": x, "y": y}, "required": ["x", "y"], "additionalProperties": False}


def action_schema(limits: PlanLimits | None) -> dict[str, Any]:
    """One action: strict (ids from the scene, integer points in range) with `limits`, structural without."""
    strict = limits is not None
    target: dict[str, Any] = {"type": "integer"}
    if limits is not None:
        target = {"enum": list(limits.scene_ids)} if limits.scene_ids else {"type": "integer"}
    rotation: dict[str, Any] = {"type": "integer", "minimum": -180, "maximum": 180} if strict else {"type": "number"}
    return {
        "type": "object",
        "properties": {"action_type": {"enum": list(PRIMITIVES)}, "target_object_id": target,
                       "rotation": rotation, "from": _point(strict), "to": _point(strict)},
        "required": list(ACTION_FIELDS),
        "additionalProperties": False,
    }


def plan_schema(limits: PlanLimits | None) -> dict[str, Any]:
    """The plan object {"actions": [...]}.

    With `limits` it is the strict schema a model is constrained by (ids from the scene, integer
    coordinates in range, at most the step budget of actions). With None it is the structural schema
    the planner parses with, so that a plan breaking a limit is classified (unknown id, out of bounds,
    too long) rather than just rejected.
    """
    actions: dict[str, Any] = {"type": "array", "items": action_schema(limits), "minItems": 1}
    if limits is not None:
        actions["minItems"] = limits.min_actions
        actions["maxItems"] = max(1, limits.step_budget)
    return {"type": "object", "properties": {"actions": actions}, "required": ["actions"],
            "additionalProperties": False}


POINT_FIRST_FIELDS = ("action_type", "from", "target_object_id", "rotation", "to")


def plan_json(actions: Sequence[dict[str, Any]], reasoning: Sequence[str] | None = None, *,
              table: dict[str, Any] | None = None, matching: str = "none", point_first: bool = False) -> dict[str, Any]:
    """A plan as the model writes it in mode "field": reasoning steps first (when given), then actions; in our
    modes the matching table before ("first") or after ("after") the reasoning, and "from" before the id."""
    body: dict[str, Any] = {}
    if table is not None and matching == "first":
        body[MATCHING_FIELD] = table
    if reasoning is not None:
        body[REASONING_FIELD] = list(reasoning)
    if table is not None and matching != "first":
        body[MATCHING_FIELD] = table
    order = POINT_FIRST_FIELDS if point_first else ACTION_FIELDS
    body["actions"] = [{k: a[k] for k in order} for a in actions]
    return body
