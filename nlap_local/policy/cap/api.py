"""Code-as-policies API: what a program reads and calls, its reference text, and its calls as NLaP plan actions."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from nlap_local.env.actions import PICK_AND_PLACE, SWEEP
from nlap_local.perception.description import (
    SPACE_HEIGHT,
    SPACE_WIDTH,
    EpisodeDescription,
    ObjectDescription,
)
from nlap_local.perception.space import plan_rotation, round_point
from nlap_local.policy.cap.sandbox import Api, ApiCall, ObjectView
from nlap_local.sim.vocab import SHAPES

# The fields of every object a program reads, in this order (API_DOC lists exactly these).
FIELDS = ("id", "shape", "texture", "center", "width", "height", "rotation")
VALUES = ("prompt", "images", "scene")
ACTIONS = ("pick_place", "sweep")
HELPERS = ("find", "match", "nearest", "distance", "midpoint", "offset")
ACTION_TYPES = {"pick_place": PICK_AND_PLACE, "sweep": SWEEP}  # API call -> the plan's action_type
MAX_ROTATION = 360  # |rotation| a program may pass, in degrees; written as the same turn in (-180, 180]
TIE = 8  # LLM units (a front-image pixel): objects this little farther than the nearest count as equally near
NO_TARGET = -1  # the id an action gets when the scene lists no object at all (no scene id is negative)
SHOWN_CHARS = 60  # the most of a value an error message quotes
SHOWN_ITEMS = 4  # a container with more items is quoted by its type and size
SHOWN_INT_BITS = 128  # an int with more bits is quoted by its size (printing one takes quadratic time)


# ---------------------------------------------------------------------------------------------------- values


def object_view(obj: ObjectDescription) -> ObjectView:
    """One described object as a program sees it (`center`, `width`, `height`, `rotation` may be None)."""
    return ObjectView(
        id=obj.id, shape=obj.shape, texture=obj.texture,
        center=None if obj.position is None else [obj.position.x, obj.position.y],
        width=None if obj.size is None else obj.size.width, height=None if obj.size is None else obj.size.height,
        rotation=obj.rotation,
    )


def episode_api(description: EpisodeDescription) -> Api:
    """The values (prompt, images, scene) and functions a program has for one described episode."""
    values = {
        "prompt": description.prompt,
        "images": {image.name: [object_view(o) for o in image.objects] for image in description.prompt_images},
        "scene": [object_view(o) for o in description.environment.objects],
    }
    return Api(values, dict(FUNCTIONS), frozenset(ACTIONS))


# ------------------------------------------------------------------------------------------------- checking


def _show(value: Any) -> str:
    """A value as an error message quotes it, in time and memory bounded whatever the value: a list, tuple or
    dict of at most SHOWN_ITEMS items with its items, each container inside it and any larger one by its type
    and size, a string cut before its repr, the whole cut to SHOWN_CHARS."""
    kind = type(value)
    if kind in (list, tuple, dict) and len(value) <= SHOWN_ITEMS:
        text = _show_items(value)
    else:
        text = _show_one(value)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def _show_items(value: list[Any] | tuple[Any, ...] | dict[Any, Any]) -> str:
    if type(value) is dict:
        return "{" + ", ".join(f"{_show_one(key)}: {_show_one(item)}" for key, item in value.items()) + "}"
    inner = ", ".join(map(_show_one, value))
    if type(value) is list:
        return f"[{inner}]"
    return f"({inner},)" if len(value) == 1 else f"({inner})"


def _show_one(value: Any) -> str:
    kind = type(value)
    if kind in (list, tuple, dict):
        return f"a {kind.__name__} of {len(value)} item{'' if len(value) == 1 else 's'}"
    if kind is str:
        return repr(value[:SHOWN_CHARS])  # cut first: the repr of a long string is as long
    if kind is int and value.bit_length() > SHOWN_INT_BITS:
        return f"an int of {value.bit_length()} bits"
    if kind in (type(None), bool, int, float):
        return repr(value)
    return "an object" if kind is ObjectView else f"a {kind.__name__}"


def _number(value: Any, what: str) -> float:
    if type(value) not in (int, float):
        raise ValueError(f"{what} must be a number, not {_show(value)}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int beyond the floats' range: the helpers' arithmetic would overflow
        finite = False
    if not finite:
        raise ValueError(f"{what} must be a finite number, not {_show(value)}")
    return value


def _coords(value: Any, what: str) -> tuple[float, float]:
    """Two finite numbers [x, y], anywhere (helpers may compute points outside the picture)."""
    if type(value) is ObjectView:
        raise ValueError(f"{what} must be a point [x, y], not an object: pass its .center")
    if value is None:
        raise ValueError(f"{what} is None: an object in a picture of one object has no position; "
                         "use the center of the matching scene object")
    if type(value) not in (list, tuple) or len(value) != 2:
        raise ValueError(f"{what} must be a point [x, y] of two numbers, not {_show(value)}")
    return _number(value[0], f"{what}'s x"), _number(value[1], f"{what}'s y")


def _point(value: Any, what: str) -> tuple[float, float]:
    """A point an action may use: inside the picture, x 0-2048 and y 0-1024."""
    x, y = _coords(value, what)
    if not (0 <= x <= SPACE_WIDTH and 0 <= y <= SPACE_HEIGHT):
        raise ValueError(f"{what} {_show(value)} lies outside the picture (x 0-{SPACE_WIDTH}, y 0-{SPACE_HEIGHT})")
    return x, y


def _rotation(value: Any) -> float:
    turn = _number(value, "rotation")
    if abs(turn) > MAX_ROTATION:
        raise ValueError(f"rotation must be degrees from -{MAX_ROTATION} to {MAX_ROTATION}, not {_show(value)}")
    return turn


def _objects(value: Any, what: str) -> list[ObjectView]:
    if type(value) not in (list, tuple) or any(type(item) is not ObjectView for item in value):
        raise ValueError(f"{what} must be a list of objects (scene, images[name] or a list made of them), "
                         f"not {_show(value)}")
    return list(value)


def _object(value: Any, what: str) -> ObjectView:
    if type(value) is not ObjectView:
        raise ValueError(f"{what} must be one object, not {_show(value)}")
    return value


def _text(value: Any, what: str) -> str | None:
    if value is not None and type(value) is not str:
        raise ValueError(f"{what} must be a string or None, not {_show(value)}")
    return value


# ------------------------------------------------------------------------------------------------- functions


def pick_place(from_xy: Any, to_xy: Any, rotation: Any = 0) -> None:
    """Suction picks the object at from_xy and puts it down at to_xy, turned clockwise by rotation degrees."""
    _point(from_xy, "from_xy")
    _point(to_xy, "to_xy")
    _rotation(rotation)


def sweep(from_xy: Any, to_xy: Any) -> None:
    """A spatula is lowered at from_xy and pushed in a straight line towards to_xy."""
    _point(from_xy, "from_xy")
    _point(to_xy, "to_xy")


def find(objects: Any, shape: Any = None, texture: Any = None) -> list[ObjectView]:
    """The objects whose shape and texture equal the given values (a value left None matches anything)."""
    items = _objects(objects, "objects")
    shape, texture = _text(shape, "shape"), _text(texture, "texture")
    return [o for o in items if (shape is None or o.shape == shape) and (texture is None or o.texture == texture)]


def match(obj: Any, objects: Any) -> ObjectView | None:
    """The first object in objects with obj's shape and texture, or None."""
    target = _object(obj, "obj")
    return next((o for o in _objects(objects, "objects") if o.shape == target.shape and o.texture == target.texture),
                None)


def nearest(objects: Any, point: Any) -> ObjectView | None:
    """The object whose center is nearest to point (the first of equals; objects without a center are skipped)."""
    items = _objects(objects, "objects")
    p = _coords(point, "point")
    placed = [o for o in items if o.center is not None]
    return min(placed, key=lambda o: math.dist(p, o.center), default=None)


def distance(p: Any, q: Any) -> float:
    """The straight-line distance between two points."""
    return math.dist(_coords(p, "p"), _coords(q, "q"))


def midpoint(p: Any, q: Any) -> list[float]:
    """The point halfway between p and q."""
    (px, py), (qx, qy) = _coords(p, "p"), _coords(q, "q")
    return [(px + qx) / 2, (py + qy) / 2]


def offset(p: Any, dx: Any, dy: Any) -> list[float]:
    """The point p moved by dx along x and dy along y."""
    x, y = _coords(p, "p")
    return [x + _number(dx, "dx"), y + _number(dy, "dy")]


FUNCTIONS: Mapping[str, Callable[..., Any]] = {  # in the order of ACTIONS + HELPERS
    "pick_place": pick_place, "sweep": sweep, "find": find, "match": match, "nearest": nearest,
    "distance": distance, "midpoint": midpoint, "offset": offset,
}

API_DOC = f"""\
Write a short program in a small part of Python. It reads the values below and calls the functions below;
each call of pick_place or sweep adds one action to the plan, and the robot runs the actions in that order
after the program has ended. The values describe the table before any action and do not change while the
program runs: to use the place where an earlier action put an object, keep that point in a variable.

Values:
  prompt  the instruction as text; each picture appears in it as {{name}},
          e.g. "Put the {{dragged_obj_1}} into the {{base_obj}}."
  images  a dict from each picture's name (the word in braces, without them) to the list of objects it shows
  scene   the list of the objects on the table now; only these can be moved

Every object has these fields, read as obj.field (a picture numbers its objects afresh: the same thing has a
different id in each picture and in the scene, so match objects by shape and texture):
  id        a number, different for every object of every picture and of the scene
  shape     its kind, e.g. "letter A", "bowl", "small block"
  texture   its colour and pattern, e.g. "red", "dark red", "red and blue stripe"
  center    [x, y], where it is in the camera's picture; None in a picture of a single object
  width     its size across in the picture, in the same units
  height    its size up and down in the picture (taller objects and objects farther back look higher)
  rotation  degrees clockwise seen from above, 0 to 359, in tasks about turning objects; None otherwise
Positions: x runs from 0 (left) to {SPACE_WIDTH} (right), y from 0 (bottom, nearest the camera) to {SPACE_HEIGHT} (top).

Actions (a point is a list or tuple of two numbers [x, y] inside the picture; pass obj.center, not obj):
  pick_place(from_xy, to_xy, rotation=0)  suction picks the object at from_xy and puts it down at to_xy,
      turned by rotation degrees (positive clockwise, negative anticlockwise, -{MAX_ROTATION} to {MAX_ROTATION})
  sweep(from_xy, to_xy)  a flat spatula is lowered at from_xy and pushed in a straight line towards to_xy,
      moving what is in its way; it stops a little before to_xy

Helpers:
  find(objects, shape=None, texture=None)  the list of the objects whose shape and texture equal the
      values given (one left out matches anything)
  match(obj, objects)  the first object in objects with the same shape and texture as obj, or None
  nearest(objects, point)  the object whose center is nearest to point, or None
  distance(p, q)  the distance between two points
  midpoint(p, q)  the point halfway between p and q
  offset(p, dx, dy)  the point [x + dx, y + dy]

The language: assignments (a = e; a, b = e; xs[i] = e), +=, if/elif/else, for x in e: (with break and
continue), pass, numbers, strings, True, False, None, lists, tuples, dicts, arithmetic, comparisons, in
(also for text: "red" in prompt), and, or, not, a if c else b, obj.field, xs[i], xs[i:j], and calls of the
functions above and of len, range, min, max, abs, round, sorted (of numbers, strings or lists of them, not
of objects; reverse=True), sum, enumerate, zip, list, int, float, str, bool. There are no methods: not xs.append(v) but
xs = xs + [v], and no text.split(). Also not allowed: import, def, lambda, class, while, try, with,
comprehensions, f-strings, print, names starting with _. Comment lines (#) only at the top, before the
code. Spacing as usual: x = 1, a + b, {{"k": v}}, a, b = pair, four spaces per block level.
"""


# ---------------------------------------------------------------------------------------- calls -> actions

_SIGNATURES = {name: inspect.signature(FUNCTIONS[name]) for name in ACTIONS}


def _space(point: tuple[float, float]) -> dict[str, int]:
    x, y = round_point(*point)
    return {"x": x, "y": y}


def _fixed(shape: str) -> bool:
    info = SHAPES.get(shape)
    return info is not None and info.fixed


def actions_from_calls(calls: Sequence[ApiCall], description: EpisodeDescription) -> tuple[dict[str, Any], ...]:
    """The program's action calls as NLaP plan actions, in order; every other call is left out (ValueError for
    an action call the API itself refuses).

    Each action is the dict the NLaP planner produces (action_type, target_object_id, rotation, from, to):
    points rounded to integers, the rotation written as the same turn in (-180, 180]. A program never names
    ids, so target_object_id is inferred from the scene as the program's earlier actions left it: an object
    a pick_place moved lies at its to_xy, an object a sweep moved somewhere along the push (from_xy to to_xy).
    1. from_xy inside the outline of an object an earlier pick_place put down (its described width x height,
       centred at that to_xy) means that object, the one put down last first: it lies on top.
    2. Otherwise the object nearest to from_xy; those within TIE of the nearest count as equally near, and
       of them the object moved last wins, then the nearer, then the one listed first.
    Objects the benchmark fixes in place (bases, sweep bounds and lines: they can be neither picked nor
    pushed) are passed over while the scene describes any other object. There is no distance cut-off: the
    id only feeds the executor's wrong_object_moved check, and a point near no object moves nothing, so it
    is classified nothing_picked whatever the id, as an NLaP action whose point misses its object is. (An
    id for "no object" would be reported as unknown_target_id, an NLaP model's invented id, a failure a
    program cannot make.) A scene that describes no object gives NO_TARGET.
    """
    objects = [o for o in description.environment.objects if o.position is not None]
    state = _Scene([o for o in objects if not _fixed(o.shape)] or objects)
    out: list[dict[str, Any]] = []
    for call in calls:
        if not call.action:
            continue
        if call.name not in _SIGNATURES:
            raise ValueError(f"{call.name}() is not an action of the API")
        try:
            bound = _SIGNATURES[call.name].bind(*call.args, **call.kwargs)
        except TypeError as exc:
            raise ValueError(f"{call.name}(): {exc}") from None
        bound.apply_defaults()
        start = _space(_point(bound.arguments["from_xy"], "from_xy"))
        end = _space(_point(bound.arguments["to_xy"], "to_xy"))
        turn = _rotation(bound.arguments.get("rotation", 0))
        kind = ACTION_TYPES[call.name]
        target = state.target((start["x"], start["y"]))
        state.move(target, (start["x"], start["y"]), (end["x"], end["y"]), put_down=kind == "pick_and_place")
        out.append({"action_type": kind, "target_object_id": target, "rotation": plan_rotation(turn),
                    "from": start, "to": end})
    return tuple(out)


class _Scene:
    """Where actions_from_calls believes each candidate object is: a segment (a point when both ends agree)."""

    def __init__(self, candidates: Sequence[ObjectDescription]) -> None:
        self.candidates = list(candidates)
        self.where: dict[int, tuple[tuple[float, float], tuple[float, float]]] = {}
        for o in self.candidates:
            centre = (0.0, 0.0) if o.position is None else (float(o.position.x), float(o.position.y))
            self.where[o.id] = (centre, centre)
        self.moved: dict[int, int] = {}  # id -> the index of the last action that moved it
        self.put_down: set[int] = set()  # ids whose last move was a pick_place (they lie at a known point)
        self.actions = 0

    def target(self, point: tuple[float, float]) -> int:
        if not self.candidates:
            return NO_TARGET
        covering = [o for o in self.candidates if o.id in self.put_down and o.size is not None
                    and abs(point[0] - self.where[o.id][1][0]) <= o.size.width / 2
                    and abs(point[1] - self.where[o.id][1][1]) <= o.size.height / 2]
        if covering:
            return max(covering, key=lambda o: self.moved[o.id]).id
        gaps = {o.id: _to_segment(point, *self.where[o.id]) for o in self.candidates}
        closest = min(gaps.values())
        near = [(index, o) for index, o in enumerate(self.candidates) if gaps[o.id] <= closest + TIE]
        best = min(near, key=lambda item: (-self.moved.get(item[1].id, -1), gaps[item[1].id], item[0]))
        return best[1].id

    def move(self, target: int, start: tuple[float, float], end: tuple[float, float], put_down: bool) -> None:
        if target in self.where:
            self.where[target] = (end, end) if put_down else (start, end)
            self.moved[target] = self.actions
            if put_down:
                self.put_down.add(target)
            else:
                self.put_down.discard(target)
        self.actions += 1


def _to_segment(point: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    """The distance from point to the segment a-b."""
    (px, py), (ax, ay), (bx, by) = point, a, b
    length = (bx - ax) ** 2 + (by - ay) ** 2
    t = 0.0 if length == 0 else min(max(((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / length, 0.0), 1.0)
    return math.dist(point, (ax + t * (bx - ax), ay + t * (by - ay)))


# ----------------------------------------------------------------------------------------- perfect text


def oracle_program(actions: Sequence[Mapping[str, Any]]) -> str:
    """The perfect-text CaP form of an NLaP plan: one literal pick_place or sweep call per action.

    Run with `episode_api` and read back with `actions_from_calls`, it gives the same action types, points
    and rotations; the ids come from the inference there. Raises ValueError for an action the API cannot
    express exactly (a point that is not integers inside the picture, a rotation outside (-180, 180], a
    sweep with a rotation).
    """
    lines = []
    for index, action in enumerate(actions, 1):
        kind = action.get("action_type")
        points = []
        for key in ("from", "to"):
            point = action.get(key)
            if not isinstance(point, Mapping):
                raise ValueError(f"action {index}: {key!r} must be a point {{'x': .., 'y': ..}}")
            x, y = point.get("x"), point.get("y")
            if type(x) is not int or type(y) is not int or not (0 <= x <= SPACE_WIDTH and 0 <= y <= SPACE_HEIGHT):
                raise ValueError(f"action {index}: {key!r} must be integers inside the picture, not {point!r}")
            points.append(f"[{x}, {y}]")
        rotation = action.get("rotation", 0)
        if type(rotation) is not int or not -180 < rotation <= 180:
            raise ValueError(f"action {index}: rotation must be an integer in (-180, 180], not {rotation!r}")
        if kind == "pick_and_place":
            extra = f", rotation={rotation}" if rotation else ""
            lines.append(f"pick_place({points[0]}, {points[1]}{extra})")
        elif kind == "sweep":
            if rotation:
                raise ValueError(f"action {index}: a sweep has no rotation, got {rotation}")
            lines.append(f"sweep({points[0]}, {points[1]})")
        else:
            raise ValueError(f"action {index}: unknown action_type {kind!r}")
    return "".join(line + "\n" for line in lines)
