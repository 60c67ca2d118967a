"""Raw model text -> validated planned actions, with a specific reason when the text is no usable plan."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from nlap_local.backends.constraint import ReasoningPrefix
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
from nlap_local.policy.schema import MATCHING_FIELD, REASONING_FIELD, plan_schema

MAX_DEPTH = 16  # a plan nests 4 deep ({"actions": [{"from": {...}}]}); deeper JSON is no plan


@dataclass(frozen=True)
class SpacePoint:
    """A point in the LLM's space (x 0-2048 left to right, y 0-1024 bottom to top); may lie outside."""

    x: float
    y: float

    @property
    def in_range(self) -> bool:
        return 0 <= self.x <= SPACE_WIDTH and 0 <= self.y <= SPACE_HEIGHT


@dataclass(frozen=True)
class PlannedAction:
    """One action as the model wrote it."""

    action_type: str
    target_object_id: int
    rotation: float
    start: SpacePoint  # the plan's "from"
    end: SpacePoint  # the plan's "to"

    def to_dict(self) -> dict[str, Any]:
        return {"action_type": self.action_type, "target_object_id": self.target_object_id,
                "rotation": self.rotation, "from": {"x": self.start.x, "y": self.start.y},
                "to": {"x": self.end.x, "y": self.end.y}}


@dataclass(frozen=True)
class ParsedPlan:
    """The reasoning and actions read from a model's text, or why there are none."""

    reasoning: tuple[str, ...]
    actions: tuple[PlannedAction, ...]
    error: str | None = None  # set when the text holds no valid plan
    backend_failed: bool = False  # no text at all: the backend failed (a server down, a timeout)
    matching: dict[str, Any] | None = None  # our matching mode: which scene object each picture shows
    failure: str | None = None  # the taxonomy reason for no plan, when it is more specific than no_valid_plan

    @property
    def valid(self) -> bool:
        return self.error is None and bool(self.actions)

    @property
    def done(self) -> bool:
        """A well-formed plan with no actions: in a closed loop's later rounds, "the task is done"."""
        return self.error is None and not self.actions and not self.backend_failed


def parse_plan(text: str, prefix: ReasoningPrefix | None, *, allow_empty: bool = False) -> ParsedPlan:
    """Read a plan with the structural schema (no id, range or length limits: those are judged later).

    Mode "field" (`prefix` None): one JSON object whose "reasoning" list comes first. Mode "prefix": free
    reasoning text, the delimiter, then the JSON object. With `allow_empty` an empty action list is a plan
    (`ParsedPlan.done`: the closed loop's "the task is done"), not an error.
    """
    reasoning: tuple[str, ...] = ()
    body = text
    if prefix is not None:
        cut = text.find(prefix.delimiter)
        if cut < 0:
            return ParsedPlan((), (), f"no delimiter {prefix.delimiter!r} between reasoning and JSON")
        reasoning = tuple(line.strip() for line in text[:cut].splitlines() if line.strip())
        body = text[cut + len(prefix.delimiter):]
    try:
        value = loads_finite(body)
    except json.JSONDecodeError as exc:
        return ParsedPlan(reasoning, (), f"not valid JSON: {exc.msg} at char {exc.pos}")
    except ValueError as exc:  # NaN / Infinity, a number no float holds, an int over Python's digit limit
        return ParsedPlan(reasoning, (), f"not valid JSON: {str(exc)[:120]}")
    except RecursionError:
        return ParsedPlan(reasoning, (), "not valid JSON: nested too deeply to decode")
    if _depth_exceeds(value, MAX_DEPTH):
        return ParsedPlan(reasoning, (), f"not a plan: the JSON nests deeper than {MAX_DEPTH} levels")
    if prefix is None and isinstance(value, dict):
        steps = value.pop(REASONING_FIELD, [])
        reasoning = tuple(str(s) for s in steps) if isinstance(steps, list) else (str(steps),)
    table = value.pop(MATCHING_FIELD, None) if isinstance(value, dict) else None
    if table is not None and not isinstance(table, dict):
        return ParsedPlan(reasoning, (), f"the {MATCHING_FIELD} table is not an object")
    problem = _schema_problem(value, allow_empty)
    if problem:
        return ParsedPlan(reasoning, (), problem, matching=table)
    return ParsedPlan(reasoning, tuple(action_from_dict(a) for a in value["actions"]), matching=table)


def loads_finite(text: str) -> Any:
    """`json.loads`, strict about numbers: NaN and Infinity are not JSON (Python accepts them), and a number
    must be a finite float (1e400 would decode to inf, a 400-digit integer overflows `float`)."""
    return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float, parse_int=_finite_int)


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(literal: str) -> float:
    value = float(literal)
    if not math.isfinite(value):
        raise ValueError(f"number {literal[:40]} is out of range")
    return value


def _finite_int(literal: str) -> int:
    value = int(literal)  # ValueError past Python's integer digit limit
    try:
        float(value)
    except OverflowError:
        raise ValueError(f"number {literal[:40]}... is out of range") from None
    return value


def _depth_exceeds(value: Any, limit: int) -> bool:
    """Whether containers nest deeper than `limit` (iterative: no recursion on hostile input)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            if depth > limit:
                return True
            stack.extend((v, depth + 1) for v in (item.values() if isinstance(item, dict) else item))
    return False


def _schema_problem(value: Any, allow_empty: bool = False) -> str | None:
    from jsonschema import Draft202012Validator
    from jsonschema.exceptions import best_match

    schema = plan_schema(None)
    if allow_empty:
        schema["properties"]["actions"]["minItems"] = 0
    error = best_match(Draft202012Validator(schema).iter_errors(value))
    if error is None:
        return None
    where = "/".join(str(p) for p in error.absolute_path) or "the top"
    return f"does not match the plan schema at {where}: {error.message}"


def action_from_dict(data: dict[str, Any]) -> PlannedAction:
    """One action of the plan JSON (already checked against the structural schema)."""
    return PlannedAction(data["action_type"], int(data["target_object_id"]), float(data["rotation"]),
                         SpacePoint(float(data["from"]["x"]), float(data["from"]["y"])),
                         SpacePoint(float(data["to"]["x"]), float(data["to"]["y"])))
