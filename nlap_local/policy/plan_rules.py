"""Our planning modes (not the paper's): anchored coordinates and a matching table, as a tightening constraint."""

# Anchored coordinates: a pick starts at the named object's described centre (or where an earlier action
# of the plan put it) and a pick-and-place ends at a described position. The matching table: before the
# actions the answer says which scene object each prompt picture shows, and the actions may then only name
# objects and places that follow from it. Both depend on what the model already wrote, which no JSON Schema
# can say; `PlanRules.refine` gives the schema of the rest at every finished object, and the local
# backends switch grammars as they decode (backends.guidance). A server gets the loosest form (stage 0).

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

from nlap_local.backends.constraint import DEFAULT_DELIMITER, OutputConstraint, ReasoningPrefix
from nlap_local.env.actions import PRIMITIVES
from nlap_local.env.view import CONSTRAINT, DEMONSTRATION, DESTINATION, MOVED
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
from nlap_local.policy.partial_json import read_partial
from nlap_local.policy.schema import (
    MATCHING_FIELD,
    MAX_REASONING_STEPS,
    MAX_STEP_CHARS,
    REASONING_FIELD,
    PlanLimits,
    action_schema,
)

if TYPE_CHECKING:
    from nlap_local.env.view import TaskFacts
    from nlap_local.perception.description import EpisodeDescription

# Pictures that show where things go (or what must not be crossed), never what is moved.
BASE_ROLES = (DESTINATION, CONSTRAINT)
# An object this close (LLM units, ~6 cm) to a position a prompt scene or frame shows stands in the way of
# whatever goes there: it may be named and put anywhere, to clear the spot (rearranging often needs that).
CLEAR_RADIUS = 120

Point = tuple[int, int]


@dataclass(frozen=True)
class Picture:
    """A prompt picture the table keys: one object (`ids` None) or a scene or frame (its objects' ids)."""

    name: str
    ids: tuple[int, ...] | None = None
    role: str = MOVED

    @property
    def is_base(self) -> bool:
        return self.ids is None and self.role in BASE_ROLES


@dataclass(frozen=True)
class PlanRules:
    """What one episode's plan may say in our modes, and the constraint that enforces it as it is written."""

    anchor: str
    matching: str
    reasoning: str  # "field": a reasoning list first (or after the table); "prefix": free text, delimiter, JSON
    primitive: str
    step_budget: int
    scene_ids: tuple[int, ...]
    centres: tuple[tuple[int, int, int], ...]  # (scene id, x, y) for every scene object with a described centre
    places: tuple[Point, ...]  # the positions the prompt's scene and frame pictures show
    pictures: tuple[Picture, ...]
    moves_unnamed: bool
    places_unnamed: bool = False
    delimiter: str = DEFAULT_DELIMITER
    prefix_chars: int = 1200
    min_actions: int = 1  # 0: an empty plan says the task is done (closed loop's later rounds)
    # The closed loop's later rounds: positions earlier rounds' tables showed (each a destination, as a
    # position the input gives), and (id, x, y) where the actions that ran put objects (a pick may start there)
    seen: tuple[Point, ...] = ()
    put: tuple[tuple[int, int, int], ...] = ()

    @classmethod
    def for_episode(cls, description: EpisodeDescription, facts: TaskFacts, step_budget: int, *,
                    anchor: str, matching: str, reasoning: str, prefix_chars: int = 1200,
                    min_actions: int = 1, seen: tuple[Point, ...] = (),
                    put: tuple[tuple[int, int, int], ...] = ()) -> PlanRules:
        scene = description.environment.objects
        centres = tuple((o.id, o.position.x, o.position.y) for o in scene if o.position is not None)
        pictures = table_pictures(description)
        places = {(o.position.x, o.position.y) for image in description.prompt_images
                  if image.kind == "scene" and any(p.name == image.name for p in pictures)
                  for o in image.objects if o.position is not None}
        return cls(anchor, matching, reasoning, facts.primitive, step_budget, description.scene_ids, centres,
                   tuple(sorted(places)), pictures, facts.moves_unnamed, facts.places_unnamed,
                   prefix_chars=prefix_chars, min_actions=min_actions, seen=seen, put=put)

    @property
    def active(self) -> bool:
        """Whether any of our modes is on (otherwise the paper's static schema applies)."""
        return self.anchor != "none" or self.matching != "none"

    # -- the constraint

    def constraint(self) -> OutputConstraint:
        """The constraint at the start: the loosest schema (what an HTTP server gets), with this as staging."""
        return self._wrap(self.schema(None, ()), staging=self)

    def refine(self, text: str) -> OutputConstraint | None:
        table, actions = self.written(text)
        if table is None and not actions:
            return None
        return _stage(self, json.dumps([table, actions], separators=(",", ":")))

    def violation(self, text: str) -> str | None:
        table, actions = self.written(text)
        if self.matching != "none" and table is None:
            return "there is no matching table"
        from jsonschema import Draft202012Validator

        for k, action in enumerate(actions):
            item = self._action_item(table, actions[:k])
            if next(Draft202012Validator(item).iter_errors(action), None) is not None:
                return (f"action {k + 1} ({action.get('action_type')} of id {action.get('target_object_id')}) "
                        f"is not one the {self.describe()} allow there")
        return None

    def describe(self) -> str:
        parts = ([f"anchored coordinates ({self.anchor} first)"] if self.anchor != "none" else []) + (
            [f"matching table ({self.matching} the reasoning)"] if self.matching != "none" else [])
        return " and ".join(parts) or "free coordinates"

    def written(self, text: str) -> tuple[dict[str, Any] | None, tuple[dict[str, Any], ...]]:
        """The finished table (None: not yet) and the finished actions of an answer that begins with `text`."""
        start = 0
        if self.reasoning == "prefix":
            cut = text.find(self.delimiter)
            if cut < 0:
                return None, ()
            start = cut + len(self.delimiter)
        part = read_partial(text, start)
        table = part.fields.get(MATCHING_FIELD) if self.matching != "none" else None
        actions = part.fields.get("actions")
        if actions is None:
            actions = part.open_items if part.open_key == "actions" else ()
        table = table if isinstance(table, dict) else None
        return table, tuple(a for a in actions if isinstance(a, dict))

    def _wrap(self, schema: dict[str, Any], staging: PlanRules | None = None) -> OutputConstraint:
        prefix = ReasoningPrefix(self.delimiter, self.prefix_chars) if self.reasoning == "prefix" else None
        return OutputConstraint.from_schema(schema, reasoning=prefix, name="action_plan", staging=staging)

    # -- schemas

    def schema(self, table: dict[str, Any] | None, done: tuple[dict[str, Any], ...]) -> dict[str, Any]:
        """The plan schema once `table` (None: not yet written) and the actions `done` are written."""
        properties: dict[str, Any] = {}
        steps = {"type": "array", "items": {"type": "string", "minLength": 1, "maxLength": MAX_STEP_CHARS},
                 "minItems": 1, "maxItems": MAX_REASONING_STEPS}
        matching = self.table_schema() if table is None else _pin(table)
        if self.matching == "first":
            properties[MATCHING_FIELD] = matching
        if self.reasoning == "field":
            properties[REASONING_FIELD] = steps
        if self.matching == "after":
            properties[MATCHING_FIELD] = matching
        # The next action is exact; any after it only strict as in the paper's schema (a later action's
        # rules depend on this one, and the grammar is tightened again when it is written).
        loose = action_schema(PlanLimits(self.scene_ids, self.step_budget))
        properties["actions"] = {"type": "array", "prefixItems": [*(_pin(a) for a in done), self._action_item(table, done)],
                                 "items": loose, "minItems": self.min_actions, "maxItems": max(1, self.step_budget)}
        return {"type": "object", "properties": properties, "required": list(properties),
                "additionalProperties": False}

    def table_schema(self) -> dict[str, Any]:
        """The table: each picture of one object -> a scene id; each scene picture -> {its id: scene id};
        null where the object is not on the table."""
        value = {"enum": [*self.scene_ids, None]}
        properties: dict[str, Any] = {}
        for picture in self.pictures:
            if picture.ids is None:
                properties[picture.name] = value
            else:
                inner = {str(i): value for i in picture.ids}
                properties[picture.name] = {"type": "object", "properties": inner, "required": list(inner),
                                            "additionalProperties": False}
        return {"type": "object", "properties": properties, "required": list(properties),
                "additionalProperties": False}

    def positions(self, done: tuple[dict[str, Any], ...]) -> dict[int, Point]:
        """Where each scene object is after the actions `done`, as the plan itself says (in a closed loop's
        later round, also where the earlier rounds' actions put it)."""
        where = {i: (x, y) for i, x, y in self.centres}
        where.update({i: (x, y) for i, x, y in self.put if i in where})
        for action in done:
            target, to = action.get("target_object_id"), action.get("to")
            if action.get("action_type") == "pick_and_place" and isinstance(target, int) and isinstance(to, dict):
                where[target] = (to["x"], to["y"])
        return where

    def in_the_way(self, where: dict[int, Point]) -> set[int]:
        """Objects standing on a position that a prompt scene or frame shows."""
        return {i for i, (x, y) in where.items()
                if any((x - px) ** 2 + (y - py) ** 2 <= CLEAR_RADIUS ** 2 for px, py in self.places)}

    def allowed(self, table: dict[str, Any] | None, where: dict[int, Point]
                ) -> tuple[list[int], dict[int, list[Point] | None]]:
        """The ids an action may name and, per id, where a pick-and-place of it may end (None: anywhere,
        for an object in the way)."""
        originals = {i: (x, y) for i, x, y in self.centres}
        blocking = self.in_the_way(where)
        if table is None:
            everywhere = sorted(set(originals.values()) | set(self.places) | set(where.values()) | set(self.seen))
            return list(self.scene_ids), {i: None if i in blocking else everywhere for i in self.scene_ids}
        bases: set[int] = set()
        moved: set[int] = set()
        for picture in self.pictures:
            value = table.get(picture.name)
            if picture.ids is None and isinstance(value, int):
                (bases if picture.is_base else moved).add(value)
            elif isinstance(value, dict):
                moved |= {v for v in value.values() if isinstance(v, int)}
        targets = moved | ((set(self.scene_ids) - bases) if self.moves_unnamed else set())
        targets = (targets or (set(self.scene_ids) - bases) or set(self.scene_ids)) | (blocking - bases)
        named = where.values() if self.places_unnamed else (where[b] for b in bases if b in where)
        common = set(named) | set(self.places) | set(self.seen)
        ends: dict[int, list[Point] | None] = {
            i: None if i in blocking and i not in moved else
            sorted(common | {p for p in (originals.get(i), where.get(i)) if p is not None}) for i in targets}
        return sorted(targets), ends

    def _action_item(self, table: dict[str, Any] | None, done: tuple[dict[str, Any], ...]) -> dict[str, Any]:
        """The schema of the next action."""
        where = self.positions(done)
        # closed loop: an object an earlier round put down may also be picked where the table shows it now
        shown = {i: (x, y) for i, x, y in self.centres} if self.put else {}
        for action in done:
            shown.pop(action.get("target_object_id"), None)  # type: ignore[arg-type]
        targets, ends = self.allowed(table, where)
        types = (self.primitive,) if self.matching != "none" else PRIMITIVES
        branches: list[dict[str, Any]] = []
        if "pick_and_place" in types:
            if self.anchor == "none":
                branches.append(_action("pick_and_place", {"enum": targets}, _free(), _free()))
            for target in targets if self.anchor != "none" else ():
                end = ends[target]
                to = _one_of([_at(p) for p in end]) if end else _free()
                starts = [where[target], *([shown[target]] if target in shown else [])] if target in where else []
                start = _one_of([_at(p) for p in dict.fromkeys(starts)]) if starts else _free()
                branches.append(_action("pick_and_place", {"enum": [target]}, start, to, point_first=self.anchor == "point"))
        if "sweep" in types:
            branches.append(_action("sweep", {"enum": targets}, _free(), _free()))
        return _one_of(branches)


def table_pictures(description: EpisodeDescription) -> tuple[Picture, ...]:
    """The prompt pictures the matching table keys, in prompt order (not demonstrations or definitions)."""
    pictures = []
    for image in description.prompt_images:
        if image.role == DEMONSTRATION:
            continue
        if image.kind == "scene":
            pictures.append(Picture(image.name, tuple(o.id for o in image.objects), image.role))
        elif image.objects:
            pictures.append(Picture(image.name, role=image.role))
    return tuple(pictures)


@lru_cache(maxsize=512)
def _stage(rules: PlanRules, written: str) -> OutputConstraint:
    table, done = json.loads(written)
    return rules._wrap(rules.schema(table, tuple(done)))


def _free() -> dict[str, Any]:
    return {"type": "object", "properties": {"x": {"type": "integer", "minimum": 0, "maximum": SPACE_WIDTH},
                                             "y": {"type": "integer", "minimum": 0, "maximum": SPACE_HEIGHT}},
            "required": ["x", "y"], "additionalProperties": False}


def _at(point: Point) -> dict[str, Any]:
    return {"type": "object", "properties": {"x": {"enum": [point[0]]}, "y": {"enum": [point[1]]}},
            "required": ["x", "y"], "additionalProperties": False}


def _one_of(options: list[dict[str, Any]]) -> dict[str, Any]:
    return options[0] if len(options) == 1 else {"anyOf": options}


def _action(kind: str, target: dict[str, Any], start: dict[str, Any], end: dict[str, Any], *,
            point_first: bool = False) -> dict[str, Any]:
    rotation = {"enum": [0]} if kind == "sweep" else {"type": "integer", "minimum": -180, "maximum": 180}
    fields = [("action_type", {"enum": [kind]}), ("target_object_id", target), ("rotation", rotation),
              ("from", start), ("to", end)]
    if point_first:  # the point is chosen and the id follows from it
        fields = [fields[0], fields[3], fields[1], fields[2], fields[4]]
    properties = dict(fields)
    return {"type": "object", "properties": properties, "required": list(properties), "additionalProperties": False}


def _pin(value: Any) -> dict[str, Any]:
    """A schema that accepts exactly `value` as the model wrote it (keys in its order)."""
    if isinstance(value, dict):
        return {"type": "object", "properties": {k: _pin(v) for k, v in value.items()}, "required": list(value),
                "additionalProperties": False}
    if value is None:
        return {"type": "null"}
    return {"enum": [value]}


def anchored_plan(actions: tuple[dict[str, Any], ...], rules: PlanRules, table: dict[str, Any] | None
                  ) -> tuple[dict[str, Any], ...]:
    """`actions` rewritten to keep `rules`: each pick starts where the plan says its object is and ends at
    the allowed position nearest to where it was meant to end (sweeps are left as they are)."""
    out: list[dict[str, Any]] = []
    for action in actions:
        if action["action_type"] != "pick_and_place" or rules.anchor == "none":
            out.append(action)
            continue
        where = rules.positions(tuple(out))
        target = action["target_object_id"]
        _, ends = rules.allowed(table, where)
        end = (action["to"]["x"], action["to"]["y"])
        options = ends.get(target) or [end]  # None (in the way) or unknown: the point as it is
        near = min(options, key=lambda p: (p[0] - end[0]) ** 2 + (p[1] - end[1]) ** 2)
        start = where.get(target, (action["from"]["x"], action["from"]["y"]))
        out.append({**action, "from": {"x": start[0], "y": start[1]}, "to": {"x": near[0], "y": near[1]}})
    return tuple(out)
