"""Every API helper, called with adversarial values as a program calls it, ends classified within bounds."""

from __future__ import annotations

import functools
import gc
import inspect
import math
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from nlap_local.perception.description import (
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)
from nlap_local.policy.cap.api import FUNCTIONS, actions_from_calls, episode_api
from nlap_local.policy.cap.outcome import clip, safe_str
from nlap_local.policy.cap.sandbox import (
    DEFAULT_LIMITS,
    ERROR,
    OK,
    REJECTED,
    Api,
    Limits,
    ObjectView,
    run_program,
)

HELPER_SECONDS = 0.25  # what one helper call may take whatever its arguments (nearest of 10,000 objects: 0.04)
HELPER_BYTES = 1_000_000  # what it may allocate at peak (a list of 10,000 objects found: 0.17 MB)
RUN_SECONDS = DEFAULT_LIMITS.wall_seconds  # a one-call program ends on another limit well before this
LIMITS = Limits(wall_seconds=20.0)  # the default limits but time: a slow machine must not change an outcome
MEMORY_MARGIN = 0.9  # below this share of max_alloc_bytes the estimate below says limit_memory cannot fire
PROPERTIES = settings(
    max_examples=400, deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

DESCRIPTION = EpisodeDescription(
    "Put the {dragged_obj} into the {base_obj}.",
    (ImageDescription("dragged_obj", "object", (ObjectDescription(1, "block", "red", None, Extent(136, 200)),)),),
    ImageDescription("environment", "scene", (
        ObjectDescription(5, "block", "red", Point(400, 300), Extent(100, 120)),
        ObjectDescription(6, "bowl", "blue", Point(1000, 500), Extent(400, 320), rotation=90),
        ObjectDescription(7, "letter A", "red", Point(2048, 0)),  # no size
    )),
)
VALUES = episode_api(DESCRIPTION).values


# ------------------------------------------------------------------------------------------- measuring a call


@dataclass
class Seen:
    """One helper call as the helper saw it: its arguments, what it returned or raised, the seconds it took and
    the bytes it allocated at peak (measured in a second call, under tracemalloc: tracing slows it down)."""

    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    result: Any = None
    error: Exception | None = None
    seconds: float = 0.0
    peak: int = 0
    same_again: bool = False  # whether the second call ended as the first (the helpers are pure functions)


def call_measured(fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any], seen: list[Seen]) -> Any:
    record = Seen(args, kwargs)
    seen.append(record)
    collecting = gc.isenabled()
    gc.disable()  # a collection of the whole test process's heap is no cost of the helper's
    tracing = tracemalloc.is_tracing()
    try:
        start = time.perf_counter()
        try:
            record.result = fn(*args, **kwargs)
        except Exception as exc:
            record.error = exc
        record.seconds = time.perf_counter() - start
        if not tracing:
            tracemalloc.start()
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        try:
            again, again_error = fn(*args, **kwargs), None
        except Exception as exc:
            again, again_error = None, exc
        record.peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        if not tracing:
            tracemalloc.stop()
        if collecting:
            gc.enable()
    record.same_again = (type(again_error), str(again_error), again) == (
        type(record.error), str(record.error), record.result)
    if record.error is not None:
        raise record.error
    return record.result


def measured_api(seen: list[Seen]) -> Api:
    """episode_api with every function measured (functools.wraps keeps the signature the checker binds)."""
    api = episode_api(DESCRIPTION)

    def wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def measured(*args: Any, **kwargs: Any) -> Any:
            return call_measured(fn, args, kwargs, seen)
        return measured

    return Api(api.values, {name: wrap(fn) for name, fn in api.functions.items()}, api.actions)


def assert_bounded(record: Seen) -> None:
    assert record.same_again
    assert record.seconds < HELPER_SECONDS, record.seconds
    assert record.peak < HELPER_BYTES, record.peak


# ------------------------------------------------------------------------------------------- adversarial values

# A recipe builds a value: ("atom", source) | ("list" | "tuple", child, width) ([child] * width) |
# ("pair" | "tpair", a, b) ([a, b] or (a, b)) | ("dict", key source, child) | ("twice", child) ([child, child]).
# Shared children make values cheap to build and huge to walk or print.
Recipe = tuple[Any, ...]

EDGE_INTS = [0, 1, -1, 360, 361, -361, 1024, 2048, 2049, 2 ** 255, 2 ** 256 - 1, -(2 ** 256 - 1), 2 ** 256,
             2 ** 1023, 2 ** 1024, -(2 ** 4000)]
EDGE_FLOATS = [math.inf, -math.inf, math.nan, 1e308, -1e308, 5e-324, -0.0, 0.5, 2048.0, 1024.0000001, 359.99]


def float_source(value: float) -> str:
    if math.isnan(value):
        return "float('nan')"
    if math.isinf(value):
        return "float('inf')" if value > 0 else "float('-inf')"
    return repr(value)


INT_ATOMS = st.one_of(st.sampled_from(EDGE_INTS), st.integers(-(2 ** 4096), 2 ** 4096)).map(repr)
FLOAT_ATOMS = st.one_of(st.sampled_from(EDGE_FLOATS), st.floats()).map(float_source)
NUMBER_ATOMS = st.one_of(INT_ATOMS, FLOAT_ATOMS, st.sampled_from(["True", "False"]))
STRING_ATOMS = st.tuples(st.sampled_from(["x", "\u00e9", "red", "bowl", "block", ""]),
                         st.sampled_from([0, 1, 2, 1000, 10_000])).map(
    lambda t: repr(t[0]) if t[1] < 2 or not t[0] else f"{t[0]!r} * {t[1] // len(t[0])}")
OBJECT_ATOMS = st.sampled_from(["scene[0]", "scene[1]", "scene[2]", "images['dragged_obj'][0]"])
OTHER_ATOMS = st.sampled_from(["None", "scene", "images", "prompt", "scene[0].center", "images['dragged_obj']",
                               "range(0)", "range(2)", "range(10000)", "range(10001)"])
ATOMS = st.one_of(NUMBER_ATOMS, STRING_ATOMS, OBJECT_ATOMS, OTHER_ATOMS).map(lambda source: ("atom", source))
KEYS = st.one_of(st.sampled_from(["'k'", "0", "None", "True", "float('nan')", "1.5"]), STRING_ATOMS)
WIDTHS = st.one_of(st.sampled_from([0, 1, 2, 3, 100, 10_000]), st.integers(0, 10_000))

POINTS = st.tuples(st.sampled_from(["pair", "tpair"]), NUMBER_ATOMS.map(lambda s: ("atom", s)),
                   NUMBER_ATOMS.map(lambda s: ("atom", s)))
OBJECT_LISTS = st.one_of(
    st.just(("atom", "scene")),
    st.tuples(st.sampled_from(["list", "tuple"]), OBJECT_ATOMS.map(lambda s: ("atom", s)), WIDTHS),
    st.tuples(st.just("pair"), OBJECT_ATOMS.map(lambda s: ("atom", s)), ATOMS),
)


def extend(children: st.SearchStrategy[Recipe]) -> st.SearchStrategy[Recipe]:
    return st.one_of(
        st.tuples(st.sampled_from(["list", "tuple"]), children, WIDTHS),
        st.tuples(st.sampled_from(["pair", "tpair"]), children, children),
        st.tuples(st.just("dict"), KEYS, children),
        st.tuples(st.just("twice"), children),
    )


SMALL = st.recursive(st.one_of(ATOMS, POINTS, OBJECT_LISTS), extend, max_leaves=6)
WRAPPERS = st.one_of(
    st.tuples(st.sampled_from(["list", "tuple"]), WIDTHS),
    st.tuples(st.just("twice")),
    st.tuples(st.just("dict"), KEYS),
)


def wrapped(base: Recipe, wrappers: list[tuple[Any, ...]]) -> Recipe:
    for wrapper in wrappers:
        if wrapper[0] == "dict":
            base = ("dict", wrapper[1], base)
        elif wrapper[0] == "twice":
            base = ("twice", base)
        else:
            base = (wrapper[0], base, wrapper[1])
    return base


DEEP = st.builds(wrapped, SMALL, st.lists(WRAPPERS, min_size=1, max_size=48))  # past max_depth (40) too
# a container of one or two items, as an error message may quote, holding up to 9 x 10,000 long strings or numbers
HUGE_TO_PRINT = st.builds(
    lambda atom, widths, top: wrapped(atom, [*(("list", width) for width in widths), top]),
    st.sampled_from(["'x' * 10000", "'\u00e9' * 10000", repr(2 ** 4096), "1e308"]).map(lambda s: ("atom", s)),
    st.lists(st.sampled_from([9, 10, 10_000]), min_size=1, max_size=2),
    st.sampled_from([("list", 1), ("tuple", 1), ("twice",), ("dict", "'key'")]),
)
RECIPES = st.one_of(POINTS, OBJECT_LISTS, ATOMS, SMALL, DEEP, HUGE_TO_PRINT)

# A call's style: each parameter gets a valid value of the kind it takes ("valid": the helper computes, on 10,000
# objects, points at the picture's edges, strings of 10,000 characters); or numbers at the bounds a program's
# numbers reach ("edge": integers of 256 bits, floats of 1e308, whose sums pass those bounds); or a value of its
# kind, adversarial (numbers of 4,096 bits, inf and nan, points far outside the picture) or valid ("kind"); or
# any value at all ("any").
IN_RANGE = st.one_of(st.integers(0, 1024), st.floats(0, 1024), st.sampled_from([0.0, 1024, 2048, 1024.0000001]))
VALID_NUMBERS = IN_RANGE.map(lambda v: ("atom", repr(v)))
EDGE_NUMBERS = st.one_of(
    st.integers(2 ** 255, 2 ** 256 - 1), st.integers(-(2 ** 256 - 1), -(2 ** 255)),
    st.sampled_from([1e308, -1e308, 1.7976931348623157e308]),
).map(lambda v: ("atom", repr(v)))
VALID_POINTS = st.one_of(
    st.tuples(st.sampled_from(["pair", "tpair"]), VALID_NUMBERS, VALID_NUMBERS),
    st.sampled_from(["scene[0].center", "scene[2].center"]).map(lambda s: ("atom", s)),
)
EDGE_POINTS = st.tuples(st.sampled_from(["pair", "tpair"]), EDGE_NUMBERS, EDGE_NUMBERS)
TEXTS = st.one_of(st.sampled_from(["'bowl'", "'block'", "'red'", "'blue'", "None"]), STRING_ATOMS).map(
    lambda s: ("atom", s))
VALID: dict[str, st.SearchStrategy[Recipe]] = {
    "objects": OBJECT_LISTS,
    "obj": OBJECT_ATOMS.map(lambda s: ("atom", s)),
    "shape": TEXTS,
    "texture": TEXTS,
    **dict.fromkeys(["from_xy", "to_xy", "point", "p", "q"], VALID_POINTS),
    **dict.fromkeys(["dx", "dy", "rotation"], VALID_NUMBERS),
}
OF_THE_KIND: dict[str, st.SearchStrategy[Recipe]] = {
    **VALID,
    "objects": st.one_of(OBJECT_LISTS, st.tuples(st.just("pair"), OBJECT_LISTS, ATOMS)),
    **dict.fromkeys(["from_xy", "to_xy", "point", "p", "q"], st.one_of(VALID_POINTS, POINTS)),
    **dict.fromkeys(["dx", "dy", "rotation"], NUMBER_ATOMS.map(lambda s: ("atom", s))),
}

EDGE: dict[str, st.SearchStrategy[Recipe]] = {
    **VALID,
    **dict.fromkeys(["from_xy", "to_xy", "point", "p", "q"], EDGE_POINTS),
    **dict.fromkeys(["dx", "dy", "rotation"], EDGE_NUMBERS),
}


def argument(param: str, style: str) -> st.SearchStrategy[Recipe]:
    if style == "valid":
        return VALID[param]
    if style == "edge":
        return EDGE[param]
    if style == "kind":
        return st.one_of(VALID[param], OF_THE_KIND[param])
    return st.one_of(OF_THE_KIND[param], RECIPES)


def atom_value(source: str) -> Any:
    # our own atom sources, as Python evaluates them; a range arrives at a helper as a list (the sandbox copies it)
    names = {"float": float, "range": lambda n: list(range(n)), **VALUES}
    return eval(source, {"__builtins__": {}}, names)


def value_of(recipe: Recipe) -> Any:
    kind = recipe[0]
    if kind == "atom":
        return atom_value(recipe[1])
    if kind == "dict":
        child = value_of(recipe[2])
        return {atom_value(recipe[1]): child, "k": child}
    if kind == "twice":
        child = value_of(recipe[1])
        return [child, child]
    if kind in ("pair", "tpair"):
        a, b = value_of(recipe[1]), value_of(recipe[2])
        return [a, b] if kind == "pair" else (a, b)
    child = value_of(recipe[1])
    return [child] * recipe[2] if kind == "list" else (child,) * recipe[2]


class Program:
    """The source that builds recipes' values line by line and calls one API function with them."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.build_bytes = 0  # what building charges, as the sandbox estimates allocation
        self.big_literal: int | None = None  # the first line with an integer literal over max_int_bits
        self.long_range = False  # a range longer than max_sequence, refused when it is copied

    def add(self, recipe: Recipe) -> str:
        kind = recipe[0]
        if kind == "atom":
            source = recipe[1]
            self._atom(source)
        elif kind == "dict":
            child = self.add(recipe[2])
            self._atom(recipe[1])
            source = f"{{{recipe[1]}: {child}, 'k': {child}}}"
            self.build_bytes += 232 + 100 * len({atom_value(recipe[1]), "k"})
        elif kind == "twice":
            child = self.add(recipe[1])
            source = f"[{child}, {child}]"
            self.build_bytes += 64 + 80
        elif kind in ("pair", "tpair"):
            a, b = self.add(recipe[1]), self.add(recipe[2])
            source = f"[{a}, {b}]" if kind == "pair" else f"({a}, {b})"
            self.build_bytes += 64 + 80
        else:
            child = self.add(recipe[1])
            source = f"[{child}] * {recipe[2]}" if kind == "list" else f"({child},) * {recipe[2]}"
            self.build_bytes += 104 + 64 + 40 * recipe[2]
        self.lines.append(f"v{len(self.lines)} = {source}")
        return f"v{len(self.lines) - 1}"

    def _atom(self, source: str) -> None:
        value = atom_value(source)
        if type(value) is int and abs(value).bit_length() > LIMITS.max_int_bits and self.big_literal is None:
            self.big_literal = len(self.lines) + 1
        if type(value) is str and source.startswith(("'", '"')) and "*" in source:
            self.build_bytes += 49 + len(value) * (1 if value.isascii() else 4)
        if source == "scene[0].center":
            self.build_bytes += 40 * 3
        if source.startswith("range(") and len(value) > LIMITS.max_sequence:
            self.long_range = True


def walk_facts(value: Any, memo: dict[int, tuple[int, int, int]]) -> tuple[int, int, int]:
    """(nesting, parts, bytes) of a value as the sandbox copies it for an API call: how deep containers nest, the
    parts its walk counts (shared ones each time), the bytes its copy is charged. Shared children are memoized."""
    kind = type(value)
    if kind not in (list, tuple, dict):
        return 0, 0, 0
    if id(value) in memo:
        return memo[id(value)]
    children = [*value, *value.values()] if kind is dict else value
    nesting, parts, cost = 0, 2 * len(value) if kind is dict else len(value), (
        232 + 100 * len(value) if kind is dict else 64 + 40 * len(value))
    for child in children:
        n, p, c = walk_facts(child, memo)
        nesting, parts, cost = max(nesting, n), parts + p, cost + c
    memo[id(value)] = facts = (1 + nesting, min(parts, 10 ** 12), min(cost, 10 ** 15))
    return facts


def result_parts(value: Any) -> int:
    """The parts the sandbox's measure of a helper's result counts (ObjectViews count their fields)."""
    kind = type(value)
    if kind is ObjectView:
        return len(value._fields) + sum(result_parts(item) for item in value._fields.values())
    if kind in (list, tuple):
        return len(value) + sum(result_parts(item) for item in value)
    return 0


def has_big_int(value: Any) -> bool:
    if type(value) is int:
        return value.bit_length() > LIMITS.max_int_bits
    return type(value) in (list, tuple) and any(map(has_big_int, value))


# ------------------------------------------------------------------------------------------- the calls


@dataclass(frozen=True)
class Call:
    name: str
    args: tuple[Recipe, ...]
    kwargs: tuple[tuple[str, Recipe], ...]


@st.composite
def calls(draw: st.DrawFn) -> Call:
    """A call of one API function: mostly one its signature binds, else one argument too many or too few, an
    unknown keyword or an argument passed twice."""
    name = draw(st.sampled_from(sorted(FUNCTIONS)))
    style = draw(st.sampled_from(["valid", "edge", "kind", "any"]))
    params = list(inspect.signature(FUNCTIONS[name]).parameters.values())
    positional: list[Recipe] = []
    keywords: list[tuple[str, Recipe]] = []
    for param in params:
        ways = ["positional", "keyword"] if not keywords else ["keyword"]
        if param.default is not inspect.Parameter.empty:
            ways.append("left out")
        way = draw(st.sampled_from(ways))
        if way == "positional":
            positional.append(draw(argument(param.name, style)))
        elif way == "keyword":
            keywords.append((param.name, draw(argument(param.name, style))))
    fault = draw(st.sampled_from([None] * 8 + ["extra", "missing", "unknown", "twice"]))
    if fault == "extra":
        positional.append(draw(RECIPES))
    elif fault == "missing" and positional:
        positional.pop()
    elif fault == "unknown":
        keywords.append(("colour", draw(RECIPES)))
    elif fault == "twice" and positional:
        keywords.append((params[0].name, draw(RECIPES)))
    return Call(name, tuple(positional), tuple(keywords))


def binding_error(call: Call) -> TypeError | None:
    try:
        inspect.signature(FUNCTIONS[call.name]).bind(*call.args, **dict(call.kwargs))
    except TypeError as exc:
        return exc
    return None


def assert_result_keeps_the_contract(name: str, args: tuple[Any, ...], kwargs: dict[str, Any], result: Any) -> None:
    bound = inspect.signature(FUNCTIONS[name]).bind(*args, **kwargs)
    bound.apply_defaults()
    given_args = bound.arguments
    if name in ("pick_place", "sweep"):
        assert result is None
    elif name == "find":
        objects = given_args["objects"]
        assert type(result) is list and all(any(o is item for item in objects) for o in result)
        for key in ("shape", "texture"):
            assert given_args[key] is None or all(getattr(o, key) == given_args[key] for o in result)
        assert len(result) == sum(1 for o in objects if (given_args["shape"] in (None, o.shape)
                                                         and given_args["texture"] in (None, o.texture)))
    elif name == "match":
        target = given_args["obj"]
        assert result is None or (any(result is o for o in given_args["objects"])
                                  and (result.shape, result.texture) == (target.shape, target.texture))
    elif name == "nearest":
        assert result is None or (any(result is o for o in given_args["objects"]) and result.center is not None)
    elif name == "distance":
        assert type(result) is float and result >= 0
    else:
        assert type(result) is list and len(result) == 2 and all(type(v) in (int, float) for v in result)


# ------------------------------------------------------------------------------------------- the properties

OBJECTS_10K = ("list", ("atom", "scene[1]"), 10_000)
ORIGIN = ("pair", ("atom", "0"), ("atom", "0"))
INT_EDGE = ("atom", repr(2 ** 256 - 1))
WORST_CASES = [  # the costliest calls known, each run whatever hypothesis draws
    Call("nearest", (OBJECTS_10K, ORIGIN), ()),  # the slowest helper: a distance to each of 10,000 objects
    Call("match", (("atom", "scene[0]"), OBJECTS_10K), ()),
    Call("find", (OBJECTS_10K, ("atom", "'x' * 10000")), (("texture", ("atom", "'\u00e9' * 10000")),)),
    # quoted in the error message: 9 x 10,000 references to one string of 10,000 characters
    Call("find", (("list", ("list", ("list", ("atom", "'x' * 10000"), 10_000), 9), 1),), ()),
    Call("offset", (("pair", INT_EDGE, ("atom", "0")), INT_EDGE, ("atom", "0")), ()),  # a result of 257 bits
    Call("pick_place", (ORIGIN, ORIGIN), (("rotation", ("atom", repr(-(2 ** 4000)))),)),
]


def worst_cases(test: Callable[..., None]) -> Callable[..., None]:
    for call in WORST_CASES:
        test = example(call)(test)
    return test


@PROPERTIES
@worst_cases
@given(calls())
def test_every_helper_called_by_a_program_ends_bounded_and_classified(call: Call) -> None:
    program = Program()
    names = [program.add(recipe) for recipe in call.args]
    named = [f"{key}={program.add(recipe)}" for key, recipe in call.kwargs]
    call_line = len(program.lines) + 1
    source = "\n".join([*program.lines, f"r = {call.name}({', '.join(names + named)})"]) + "\n"
    seen: list[Seen] = []
    outcome = run_program(source, measured_api(seen), LIMITS)

    assert outcome.seconds < RUN_SECONDS, outcome.seconds
    assert outcome.rule != "internal" and len(outcome.message) <= 300, outcome.message
    assert len(seen) <= 1
    for record in seen:
        assert_bounded(record)
    bound = binding_error(call)
    if len(source.encode()) > LIMITS.max_source_bytes:
        assert (outcome.status, outcome.rule) == (REJECTED, "too_long")
        return
    if program.big_literal is not None:
        assert (outcome.status, outcome.rule, outcome.line) == (REJECTED, "limit_int", program.big_literal)
        return
    if bound is not None:
        assert (outcome.status, outcome.rule, outcome.line) == (REJECTED, "api_args", call_line)
        assert outcome.message == clip(f"{call.name}(): {bound}")
        return
    assert outcome.status != REJECTED, (outcome.rule, outcome.message)

    # what copying the arguments for the call may run into
    values = [value_of(recipe) for recipe in call.args] + [value_of(recipe) for _, recipe in call.kwargs]
    facts = [walk_facts(value, {}) for value in values]
    spent = program.build_bytes + 2 * sum(cost for _, _, cost in facts)  # each argument is copied twice
    possible = set()
    if any(nesting > LIMITS.max_depth for nesting, _, _ in facts):
        possible.add("limit_depth")
    if program.long_range or any(1 + parts > LIMITS.max_value_nodes for _, parts, _ in facts):
        possible.add("limit_sequence")
    if spent > MEMORY_MARGIN * LIMITS.max_alloc_bytes:
        possible.add("limit_memory")
    if not seen:
        assert possible, (outcome.rule, outcome.line, outcome.message)
        assert outcome.status == ERROR and outcome.rule in possible, outcome.rule
        assert outcome.line is not None and outcome.line <= call_line
        return
    assert not possible - {"limit_memory"}, possible  # a refusal of these comes before the call

    record = seen[0]
    assert len(record.args) == len(call.args) and list(record.kwargs) == [key for key, _ in call.kwargs]
    if record.error is not None:
        assert type(record.error) is ValueError, repr(record.error)
        message = clip(f"{call.name}(): ValueError: {safe_str(record.error)}")
        assert (outcome.status, outcome.rule, outcome.line, outcome.message) == (ERROR, "api_error", call_line, message)
        assert outcome.calls == ()
        return
    assert_result_keeps_the_contract(call.name, record.args, record.kwargs, record.result)
    assert [(c.name, c.line, c.action) for c in outcome.calls] == [
        (call.name, call_line, call.name in ("pick_place", "sweep"))]
    # what measuring and checking its result may run into, in that order
    parts = 1 + result_parts(record.result)
    if parts > LIMITS.max_value_nodes:
        assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "limit_sequence", call_line)
    else:
        expected: set[tuple[str, str | None, int | None]] = (
            {(ERROR, "limit_int", call_line)} if has_big_int(record.result) else {(OK, None, None)})
        if spent + 40 * parts > MEMORY_MARGIN * LIMITS.max_alloc_bytes:
            expected.add((ERROR, "limit_memory", call_line))
        assert (outcome.status, outcome.rule, outcome.line) in expected, outcome.message
    if outcome.status == OK and outcome.actions:
        (action,) = actions_from_calls(outcome.calls, DESCRIPTION)
        args = inspect.signature(FUNCTIONS[call.name]).bind(*record.args, **record.kwargs).arguments
        for key, point in (("from", args["from_xy"]), ("to", args["to_xy"])):
            assert action[key] == {"x": round(point[0]), "y": round(point[1])}


@PROPERTIES
@worst_cases
@given(calls())
def test_every_helper_called_directly_ends_bounded_and_classified(call: Call) -> None:
    # values no program can pass too (integers of thousands of bits, nesting past max_depth): the helpers
    # themselves are bounded, not only the sandbox in front of them
    args = tuple(value_of(recipe) for recipe in call.args)
    kwargs = {key: value_of(recipe) for key, recipe in call.kwargs}
    seen: list[Seen] = []
    try:
        result = call_measured(FUNCTIONS[call.name], args, kwargs, seen)
    except (TypeError, ValueError) as exc:
        assert (type(exc) is TypeError) == (binding_error(call) is not None), repr(exc)
        assert len(str(exc)) <= 250, str(exc)
    else:
        assert binding_error(call) is None
        assert_result_keeps_the_contract(call.name, args, kwargs, result)
    assert_bounded(seen[0])
