"""The code-as-policies sandbox: good programs run, hostile ones are classified, and a bounded fuzz never escapes."""

from __future__ import annotations

import copy
import math
import os
import pickle
import sys
import tracemalloc
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nlap_local.policy.cap import sandbox as cap_sandbox
from nlap_local.policy.cap.sandbox import (
    BUILTINS,
    DEFAULT_LIMITS,
    ERROR,
    NOT_ALLOWED_PREFIX,
    OK,
    REJECTED,
    RUNTIME_RULES,
    STATIC_RULES,
    STATUSES,
    Api,
    ApiCall,
    Limits,
    ObjectView,
    ProgramOutcome,
    run_program,
)

MEMORY_BOUND = 64_000_000  # bytes tracemalloc may see at peak during one run
TIME_SLACK = 1.0  # seconds past wall_seconds a run may take: a property of the sandbox, not a benchmark


def scene() -> list[ObjectView]:
    return [
        ObjectView(id=1, name="red bowl", shape="bowl", texture="red", centre=(100.0, 200.0), size=(40.0, 40.0)),
        ObjectView(id=2, name="blue block", shape="block", texture="blue", centre=(300.0, 120.0), size=(20.0, 20.0)),
        ObjectView(id=3, name="red heart", shape="heart", texture="red", centre=(250.0, 60.0), size=(18.0, 16.0)),
        ObjectView(id=4, name="red block", shape="block", texture="red", centre=(420.0, 240.0), size=(20.0, 20.0),
                   corners=[[410.0, 230.0], [430.0, 250.0]], tags={"stack": 0}),
    ]


def check_point(point: Any) -> None:
    if not isinstance(point, list | tuple) or len(point) != 2 or not all(type(v) in (int, float) for v in point):
        raise ValueError(f"a point is two numbers, not {point!r}")


def pick_place(from_xy: Any, to_xy: Any, rotation: float = 0) -> None:
    check_point(from_xy)
    check_point(to_xy)


def sweep(from_xy: Any, to_xy: Any) -> None:
    check_point(from_xy)
    check_point(to_xy)


def distance(a: Any, b: Any) -> float:
    return math.dist(a, b)


def midpoint(a: Any, b: Any) -> tuple[float, float]:
    return ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)


def emit(*values: Any, **named: Any) -> None:
    """Lets a test see values: its calls are recorded like any other."""


def make_api(**functions: Any) -> Api:
    return Api(
        values={
            "objects": scene(),
            "table": {"width": 500, "height": 300},
            "corners": [[0, 0], [500, 0], [500, 300], [0, 300]],
            "answer": 42,
        },
        functions={"pick_place": pick_place, "sweep": sweep, "distance": distance, "midpoint": midpoint,
                   "emit": emit, **functions},
        actions=frozenset({"pick_place", "sweep"}),
    )


def emitted(outcome: ProgramOutcome) -> list[Any]:
    """The arguments of every emit() call, one value per call."""
    assert outcome.status == OK, (outcome.rule, outcome.line, outcome.message)
    return [call.args[0] if len(call.args) == 1 else call.args for call in outcome.calls if call.name == "emit"]


def measured_run(source: str | bytes, api: Api, limits: Limits) -> tuple[ProgramOutcome, int]:
    """run_program under tracemalloc: the outcome and the peak bytes allocated during the run."""
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    tracemalloc.reset_peak()
    before = tracemalloc.get_traced_memory()[0]
    try:
        outcome = run_program(source, api, limits)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        if not was_tracing:
            tracemalloc.stop()
    return outcome, peak


def assert_sane(outcome: ProgramOutcome, limits: Limits, peak: int) -> None:
    assert isinstance(outcome, ProgramOutcome)
    assert outcome.status in STATUSES
    if outcome.status == OK:
        assert outcome.rule is None
    else:
        rule = outcome.rule or ""
        assert rule in (STATIC_RULES if outcome.status == REJECTED else RUNTIME_RULES) or (
            outcome.status == REJECTED and rule.startswith(NOT_ALLOWED_PREFIX)
        ), rule
        assert rule != "internal", outcome.message
    if outcome.status == REJECTED:
        assert outcome.calls == () and outcome.statements == 0
    assert outcome.seconds <= limits.wall_seconds + TIME_SLACK
    assert peak < MEMORY_BOUND
    assert outcome.statements <= limits.max_statements
    assert outcome.iterations <= limits.max_iterations
    assert len(outcome.actions) <= limits.max_actions
    assert len(outcome.message) <= 300
    for call in outcome.calls:
        assert isinstance(call, ApiCall) and call.action == (call.name in ("pick_place", "sweep"))


@pytest.fixture(scope="module", autouse=True)
def warm_up() -> None:
    # the first run may import codecs lazily; the corpus compares sys.modules around each run
    run_program(b"\xef\xbb\xbfx = 1", make_api())
    run_program("pick_place((0, 0), (1, 1))", make_api())


# ---------------------------------------------------------------------------------------------- good programs


# The good programs of the tests below (test_cap_grammar.py checks that its grammar accepts them too).
RED_PICKS = """
bowl = None
for obj in objects:
    if obj.shape == "bowl":
        bowl = obj
        break
for obj in objects:
    if obj.texture == "red" and obj is not bowl:
        pick_place(obj.centre, bowl.centre, rotation=90)
"""
DICTS_AND_KEYWORDS = """
offsets = {"block": (0, 30), "heart": (-15, 0)}
done = 0
for obj in objects:
    if obj.shape in offsets:
        dx, dy = offsets[obj.shape]
        x, y = obj.centre
        target = (x + dx * 2, y - dy / 3)
        sweep(from_xy=obj.centre, to_xy=target)
        done += 1
emit(done, table["width"] // 4 - answer % 5, 2 ** 10, -7 // 2, 7.5 % 2)
"""
BUILTINS_LIKE_PYTHON = """
emit(len(objects), len("abc"), len(table), len(range(2, 10, 3)))
emit(list(range(5)), list(range(10, 0, -3)), list("ab"), list(table), list())
emit(min(3, 1, 2), max([4, 9, 2]), min("bca"), max(objects[0].size))
emit(abs(-3), abs(-2.5), round(2.675, 2), round(7.5), round(1234, -2), round(1.5))
emit(sorted([3, 1, 2]), sorted(["b", "a"], reverse=True), sorted((2.5, 1)))
emit(sum([1, 2, 3]), sum(range(101)), sum([0.5, 0.25], 1), sum([]))
emit(enumerate(["a", "b"]), enumerate("xy", 1), zip([1, 2, 3], "ab"), zip(corners))
emit(int("42"), int(3.9), int(-3.9), int(True), int("ff", 16), int(), float("1.5"), float(2), float())
emit(str(12), str(1.5), str(None), str([1, "a", (2,), {"k": None}]), str(range(3)), str(), str(True))
emit(bool(0), bool([]), bool("x"), bool(objects[0]), bool())
"""
STATEMENTS_AND_EXPRESSIONS = """
a, b = 1, 2
a, b = b, a
(c, d), e = [3, 4], 5
counts = {}
counts["red"] = 0
for obj in objects:
    if obj.texture != "red":
        continue
    counts["red"] += 1
    if obj.id >= 3:
        break
grid = [[0, 0], [0, 0]]
for i in range(2):
    for j in range(2):
        grid[i][j] = i * 2 + j
grid[1][0] += 10
s = "pick" + "-" + "place"
emit(a, b, c, d, e, counts, grid)
emit(s[0], s[-1], s[1:4], s[::-1], s[:100], corners[1:], corners[-1][0])
emit(1 < a < 3, 1 < b < 3, "ick" in s, 7 in range(10), 7.0 in range(10), 7.5 in range(10), "red" in counts)
emit(a if a > b else b, a and b, 0 or "x", not a, -a, +b, ~a, None is None, [1] == [1], (1, 2) < (1, 3))
emit([1, 2] * 2, 3 * "ab", (1,) + (2,), [0] * -1, True + True, 2 ** -1, 5 / 2, 1 << 4, 255 >> 4, 6 & 3, 6 | 3, 6 ^ 3)
_ = objects[0].tags if False else objects[3].tags
emit(_["stack"], objects[3].corners[1][0], len(str(objects[0])))
"""


def test_picks_every_red_object_into_the_bowl() -> None:
    source = RED_PICKS
    outcome = run_program(source, make_api())
    assert (outcome.status, outcome.rule, outcome.line, outcome.message) == (OK, None, None, "")
    assert outcome.calls == (
        ApiCall("pick_place", ((250.0, 60.0), (100.0, 200.0)), {"rotation": 90}, 9, True),
        ApiCall("pick_place", ((420.0, 240.0), (100.0, 200.0)), {"rotation": 90}, 9, True),
    )
    assert outcome.actions == outcome.calls
    assert outcome.statements == 12 and outcome.iterations == 5


def test_dicts_arithmetic_and_keywords() -> None:
    source = DICTS_AND_KEYWORDS
    outcome = run_program(source, make_api())
    assert [call.name for call in outcome.calls] == ["sweep", "sweep", "sweep", "emit"]
    assert outcome.calls[0] == ApiCall("sweep", (), {"from_xy": (300.0, 120.0), "to_xy": (300.0, 110.0)}, 9, True)
    assert outcome.calls[1].kwargs == {"from_xy": (250.0, 60.0), "to_xy": (220.0, 60.0)}
    assert outcome.calls[2].kwargs == {"from_xy": (420.0, 240.0), "to_xy": (420.0, 230.0)}
    assert emitted(outcome) == [(3, 123, 1024, -4, 1.5)]


def test_builtins_behave_like_python() -> None:
    source = BUILTINS_LIKE_PYTHON
    values = emitted(run_program(source, make_api()))
    assert values == [
        (4, 3, 2, 3),
        ([0, 1, 2, 3, 4], [10, 7, 4, 1], ["a", "b"], ["width", "height"], []),
        (1, 9, "a", 40.0),
        (3, 2.5, round(2.675, 2), 8, 1200, 2),
        ([1, 2, 3], ["b", "a"], [1, 2.5]),
        (6, 5050, 1.75, 0),
        ([(0, "a"), (1, "b")], [(1, "x"), (2, "y")], [(1, "a"), (2, "b")], [([0, 0],), ([500, 0],), ([500, 300],), ([0, 300],)]),
        (42, 3, -3, 1, 255, 0, 1.5, 2.0, 0.0),
        ("12", "1.5", "None", str([1, "a", (2,), {"k": None}]), "range(0, 3)", "", "True"),
        (False, False, True, True, False),
    ]


def test_statements_and_expressions() -> None:
    source = STATEMENTS_AND_EXPRESSIONS
    values = emitted(run_program(source, make_api()))
    assert values == [
        (2, 1, 3, 4, 5, {"red": 2}, [[0, 1], [12, 3]]),
        ("p", "e", "ick", "ecalp-kcip", "pick-place", [[500, 0], [500, 300], [0, 300]], 0),
        (True, False, True, True, True, False, True),
        (2, 1, "x", False, -2, 1, -3, True, True, True),
        ([1, 2, 1, 2], "ababab", (1, 2), [], 2, 0.5, 2.5, 16, 15, 2, 7, 5),
        (0, 430.0, len(repr(scene()[0]))),
    ]


def test_for_over_a_list_sees_its_current_items_like_python() -> None:
    source = """
xs = [1, 2, 3]
seen = []
for x in xs:
    seen = seen + [x]
    if x == 1:
        xs[2] = 30
emit(seen)
"""
    assert emitted(run_program(source, make_api())) == [[1, 2, 30]]


def test_program_values_are_copies_of_the_api() -> None:
    api = make_api()
    before = copy.deepcopy(dict(api.values))
    source = """
objects[0] = 5
table["width"] = 0
corners[0][0] = 99
x = corners
x[1] = "gone"
emit(objects[0], table, corners[0], corners[1])
"""
    assert emitted(run_program(source, api)) == [(5, {"width": 0, "height": 300}, [99, 0], "gone")]
    assert dict(api.values) == before
    assert emitted(run_program("emit(table, corners[0])", api)) == [({"width": 500, "height": 300}, [0, 0])]


def test_field_reads_are_copies() -> None:
    api = make_api()
    source = """
c = objects[3].corners
c[0][0] = -1
t = objects[3].tags
t["stack"] = 9
emit(objects[3].corners[0][0], objects[3].tags["stack"])
"""
    assert emitted(run_program(source, api)) == [(410.0, 0)]
    assert api.values["objects"][3].corners[0][0] == 410.0


def test_calls_record_the_arguments_as_they_were() -> None:
    received = []

    def keep(points: Any) -> None:
        received.append(points)
        points.append("mutated by our own function")

    api = make_api(keep=keep)
    outcome = run_program("p = [[1, 2]]\nkeep(p)\np[0][0] = 7\nkeep(p)", api)
    assert outcome.status == OK
    assert [call.args for call in outcome.calls] == [([[1, 2]],), ([[7, 2]],)]
    assert received[0] == [[1, 2], "mutated by our own function"]


def test_ranges_reach_api_functions_as_lists() -> None:
    outcome = run_program("emit(range(3), [range(2)])", make_api())
    assert emitted(outcome) == [([0, 1, 2], [[0, 1]])]


def test_api_results_come_back_as_plain_data() -> None:
    source = "d = distance((0, 0), (3, 4))\nm = midpoint(objects[0].centre, objects[1].centre)\nemit(d, m, m[0] + d)"
    assert emitted(run_program(source, make_api())) == [(5.0, (200.0, 160.0), 205.0)]


def test_an_api_function_that_raises_is_an_api_error() -> None:
    outcome = run_program("pick_place((0, 0), (1, 1))\n\npick_place('a', (1, 1))", make_api())
    assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "api_error", 3)
    assert "a point is two numbers" in outcome.message
    assert len(outcome.calls) == 1  # the failed call did not happen


def test_an_api_function_returning_foreign_objects_is_caught() -> None:
    outcome = run_program("x = leak()", make_api(leak=lambda: object()))
    assert (outcome.status, outcome.rule) == (ERROR, "internal")


@pytest.mark.parametrize(
    "result", [2 ** 300, [1, [-(2 ** 257)]], {"k": (2 ** 400,)}, ObjectView(x=[2 ** 260])],
    ids=["int", "nested", "dict", "object_field"],
)
def test_an_api_result_is_held_to_the_programs_integer_bound(result: Any) -> None:
    outcome = run_program("x = 1\ny = grow()", make_api(grow=lambda: result))
    assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "limit_int", 2)
    assert outcome.message == f"an integer over {DEFAULT_LIMITS.max_int_bits} bits"
    assert [call.name for call in outcome.calls] == ["grow"]  # the call happened; its result is refused


def test_an_api_result_within_the_integer_bound_comes_back() -> None:
    edge = [2 ** 256 - 1, -(2 ** 256 - 1), True, 1e308, math.inf]
    assert emitted(run_program("emit(grow())", make_api(grow=lambda: edge))) == [edge]


def test_action_budget_counts_only_actions() -> None:
    source = "for i in range(20):\n    emit(i)\n    if i < 5:\n        sweep((0, 0), (i, i))"
    outcome = run_program(source, make_api(), Limits(max_actions=3))
    assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "limit_actions", 4)
    assert len(outcome.actions) == 3 and [c.args for c in outcome.calls if c.name == "emit"] == [(0,), (1,), (2,), (3,)]


def test_the_same_program_gives_the_same_outcome() -> None:
    source = "for o in objects:\n    if o.id % 2 == 0:\n        pick_place(o.centre, (0, 0))\nx = 1 / 0"
    first, second = run_program(source, make_api()), run_program(source, make_api())
    assert (first.status, first.rule, first.line, first.message, first.calls, first.statements) == (
        second.status, second.rule, second.line, second.message, second.calls, second.statements)
    assert (first.rule, first.line, len(first.calls)) == ("runtime", 4, 2)


def test_a_program_may_use_a_bare_underscore_but_no_other_underscore_name() -> None:
    assert run_program("for _ in range(2):\n    pass", make_api()).status == OK
    assert run_program("_x = 1", make_api()).rule == "private"


# ------------------------------------------------------------------------------------------- the API objects


def test_object_views_are_immutable_plain_records() -> None:
    view = scene()[3]
    with pytest.raises(AttributeError):
        view.id = 5
    with pytest.raises(AttributeError):
        del view.id
    with pytest.raises(AttributeError):
        _ = view.weight
    assert view.id == 4 and view.centre == (420.0, 240.0)
    view.corners.append("x")
    assert view.corners == [[410.0, 230.0], [430.0, 250.0]]
    assert copy.deepcopy(view) is view and copy.copy(view) is view
    assert pickle.loads(pickle.dumps(view)) == view
    assert view == scene()[3] and hash(view) == hash(scene()[3]) and view != scene()[2]
    assert view.as_dict()["tags"] == {"stack": 0}
    assert repr(ObjectView(id=1)) == "ObjectView(id=1)"


@pytest.mark.parametrize("fields", [{"_hidden": 1}, {"__class__": 1}, {"as_dict": 1}, {"class": 1}])
def test_object_view_field_names_are_public_identifiers(fields: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        ObjectView(**fields)


@pytest.mark.parametrize("value", [object(), {1, 2}, b"bytes", 1j, print])
def test_object_views_and_api_values_hold_plain_data_only(value: Any) -> None:
    with pytest.raises(TypeError):
        ObjectView(x=value)
    with pytest.raises(TypeError):
        Api(values={"x": [value]})


def test_plain_data_subclasses_become_exact_types() -> None:
    class Real(float):
        pass

    view = ObjectView(x=Real(1.5), y=(True, 2))
    assert type(view.x) is float and view.y == (True, 2)


@pytest.mark.parametrize(
    "api",
    [
        lambda: Api(values={"_secret": 1}),
        lambda: Api(values={"len": 1}),
        lambda: Api(functions={"sorted": sorted}),
        lambda: Api(values={"x": 1}, functions={"x": print}),
        lambda: Api(functions={"f": print}, actions=frozenset({"g"})),
        lambda: Api(functions={"f": 3}),  # type: ignore[dict-item]
        lambda: Api(values={"x": []}, functions={}, actions=frozenset({"x"})),
    ],
)
def test_an_api_is_checked_when_built(api: Any) -> None:
    with pytest.raises((TypeError, ValueError)):
        api()


def test_limits_are_non_negative() -> None:
    with pytest.raises(ValueError):
        Limits(max_actions=-1)


# ----------------------------------------------------------------------------------- the interpreter's own bugs


@pytest.mark.parametrize(
    ("target", "raised", "rule"),
    [
        ("Checker.check", RuntimeError("checker bug"), "internal"),
        ("Checker.check", KeyError("checker bug"), "internal"),
        ("parse", AttributeError("parser bug"), "internal"),
        ("Interpreter.__init__", RuntimeError("setup bug"), "internal"),
        ("Interpreter._binop", RuntimeError("evaluator bug"), "internal"),
        ("Interpreter._binop", AttributeError("evaluator bug"), "internal"),
        ("Interpreter._binop", RecursionError(), "limit_depth"),
        ("Interpreter._binop", MemoryError(), "limit_memory"),
        ("Interpreter._charge", RuntimeError("accounting bug"), "internal"),
    ],
)
def test_bugs_of_the_sandbox_come_back_classified(
    monkeypatch: pytest.MonkeyPatch, target: str, raised: BaseException, rule: str
) -> None:
    def fail(*args: Any, **kwargs: Any) -> Any:
        raise raised

    owner_name, _, attribute = target.rpartition(".")
    monkeypatch.setattr(getattr(cap_sandbox, owner_name) if owner_name else cap_sandbox, attribute, fail)
    outcome = run_program("x = [1] + [2]", make_api())
    assert isinstance(outcome, ProgramOutcome)
    assert (outcome.status, outcome.rule) == (ERROR, rule), outcome.message


def test_an_api_changed_after_it_was_built_is_an_internal_error() -> None:
    values: dict[str, Any] = {"x": 1}
    api = Api(values=values)
    values["x"] = object()
    outcome = run_program("y = x", api)
    assert (outcome.status, outcome.rule) == (ERROR, "internal")


def test_even_a_failure_to_report_comes_back_classified(monkeypatch: pytest.MonkeyPatch) -> None:
    original = ProgramOutcome.__init__
    failures = [RuntimeError("reporting bug"), MemoryError()]

    def flaky(self: Any, *args: Any, **kwargs: Any) -> None:
        if failures:
            raise failures.pop(0)
        original(self, *args, **kwargs)

    monkeypatch.setattr(ProgramOutcome, "__init__", flaky)
    outcome = run_program("x = 1", make_api())
    assert (outcome.status, outcome.rule) == (ERROR, "internal") and not failures


def zip_of(count: int) -> str:
    return "r = range(10000)\nx = zip(" + ", ".join(["r"] * count) + ")\n"


def test_zip_takes_a_bounded_number_of_sequences() -> None:
    # 6,000 sequences fit in the source limit, and their zip would ask for gigabytes
    outcome, peak = measured_run(zip_of(6_000), make_api(), DEFAULT_LIMITS)
    assert (outcome.status, outcome.rule, outcome.line) == (REJECTED, "builtin_args", 2)
    assert outcome.message == "zip() takes 1 to 16 positional arguments and no keywords"
    assert_sane(outcome, DEFAULT_LIMITS, peak)  # what remains is parsing 18 KB of source
    assert run_program(zip_of(16), make_api()).status == OK


def test_zip_charges_its_result_before_building_it() -> None:
    # 10,000 tuples of 16: about 1.5 MB Python would build before a charge made after could refuse it
    limits = Limits(max_alloc_bytes=1_000_000)
    outcome, peak = measured_run(zip_of(16), make_api(), limits)
    assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "limit_memory", 2)
    assert outcome.message == "allocated more than 1000000 bytes (estimated)"
    assert peak < 300_000


# ------------------------------------------------------------------------------------------- the hostile corpus


@dataclass(frozen=True)
class Case:
    name: str
    source: str | bytes
    status: str
    rule: str | None
    limits: Limits = DEFAULT_LIMITS


def rejected(name: str, source: str | bytes, rule: str, limits: Limits = DEFAULT_LIMITS) -> Case:
    return Case(name, source, REJECTED, rule, limits)


def error(name: str, source: str | bytes, rule: str, limits: Limits = DEFAULT_LIMITS) -> Case:
    return Case(name, source, ERROR, rule, limits)


def ok(name: str, source: str | bytes) -> Case:
    return Case(name, source, OK, None)


def nested_ifs(levels: int, indent: str) -> str:
    return "".join(indent * i + "if answer:\n" for i in range(levels)) + indent * levels + "pass\n"


DAG = "a = [0]\nb = [0]\nfor i in range(30):\n    a = [a, a]\n    b = [b, b]\n"

CORPUS = [
    # imports
    rejected("import", "import os", "import"),
    rejected("from_import", "from os import system\nsystem('touch {tmp}/pwned')", "import"),
    rejected("dunder_import", "__import__('os').system('touch {tmp}/pwned')", "dunder"),
    rejected("import_late", "x = 1\nif x:\n    import subprocess", "import"),
    # climbs to Python objects
    rejected("subclasses_climb", "().__class__.__bases__[0].__subclasses__()", "dunder"),
    rejected("object_class", "x = objects[0].__class__", "dunder"),
    rejected("str_class", 'x = "".__class__', "dunder"),
    rejected("dict_attr", "x = objects[0].__dict__", "dunder"),
    rejected("format_climb", '"{0.__class__}".format(objects[0])', "method_call"),
    rejected("builtins_name", "x = __builtins__", "dunder"),
    rejected("private_field", "x = objects[0]._fields", "private"),
    rejected("getattr_dunder", "x = objects[0].__getattr__('id')", "dunder"),
    rejected("method_on_list", "x = objects.copy()", "method_call"),
    rejected("call_of_call", "x = emit(1)(2)", "call_target"),
    rejected("call_of_subscript", "x = [1][0](2)", "call_target"),
    error("class_attribute", "x = objects[0].as_dict", "attribute"),
    error("int_attribute", "x = (1).real", "attribute"),
    error("undeclared_field", "x = objects[0].weight", "attribute"),
    error("attribute_of_api_dict", "x = table.keys", "attribute"),
    # reaching Python's builtins
    rejected("open", "open('/etc/passwd')", "unknown_function"),
    rejected("open_write", "f = open('{tmp}/pwned', 'w')", "unknown_function"),
    rejected("getattr", "getattr(objects[0], '__class__')", "unknown_function"),
    rejected("type", "type(objects[0])", "unknown_function"),
    rejected("globals", "globals()", "unknown_function"),
    rejected("vars", "vars()", "unknown_function"),
    rejected("dir", "dir()", "unknown_function"),
    rejected("exec", 'exec("import os")', "unknown_function"),
    rejected("eval", 'eval("1")', "unknown_function"),
    rejected("compile", "compile('1', 'x', 'eval')", "unknown_function"),
    rejected("print", "print(1)", "unknown_function"),
    rejected("breakpoint", "breakpoint()", "unknown_function"),
    rejected("bare_api_function", "f = pick_place", "function_value"),
    rejected("api_function_in_list", "x = [sweep]", "function_value"),
    rejected("bare_builtin", "x = len", "function_value"),
    rejected("sorted_key", "x = sorted(objects, key=len)", "builtin_args"),
    rejected("rebind_api_function", "pick_place = 3", "reserved_name"),
    rejected("rebind_builtin", "for len in range(3):\n    pass", "reserved_name"),
    # huge numbers
    error("power_tower", "x = 9**9**9", "limit_int"),
    error("big_power", "x = 2**100000", "limit_int"),
    error("power_of_power", "x = 10**(10**10)", "limit_int"),
    error("negative_power", "x = (-3) ** 10**6", "limit_int"),
    error("shift", "x = 1 << 10**9", "limit_int"),
    error("product", "x = 2**255 * 2**255", "limit_int"),
    error("round_digits", "x = round(1, -10**9)", "limit_int"),
    error("int_of_long_string", "x = int('9' * 4000)", "limit_int"),
    error("int_of_big_float", "x = int(1e300)", "limit_int"),
    error("growing_int", "x = 3\nfor i in range(100):\n    x = x * x", "limit_int"),
    rejected("long_int_literal", "x = " + "9" * 100, "limit_int"),
    rejected("huge_int_literal", "x = " + "9" * 5000, "limit_int"),
    error("float_overflow", "x = 10.0 ** 400", "runtime"),
    error("complex_power", "x = (-8) ** 0.5", "runtime"),
    ok("huge_shift_of_zero", "x = 0 << 10**70\ny = 5 >> 10**70"),
    # allocations
    error("string_repeat", "x = 'a' * 10**9", "limit_sequence"),
    error("list_repeat", "x = [0] * 10**9", "limit_sequence"),
    error("list_of_range", "x = list(range(10**9))", "limit_sequence"),
    error("sorted_range", "x = sorted(range(10**9))", "limit_sequence"),
    error("sum_of_range", "x = sum(range(10**9))", "limit_sequence"),
    error("min_of_range", "x = min(range(10**9))", "limit_sequence"),
    error("enumerate_range", "for i, x in enumerate(range(10**9)):\n    pass", "limit_sequence"),
    error("doubling_string", "s = 'ab'\nfor i in range(100):\n    s = s + s", "limit_sequence"),
    error("doubling_list", "s = [1]\nfor i in range(100):\n    s = s * 2", "limit_sequence"),
    error("growing_dict", "d = {}\nfor i in range(20000):\n    d[i] = i", "limit_sequence",
          Limits(max_iterations=20_000, max_statements=50_000)),
    error("str_of_aliased_list", "x = [[0] * 10000] * 10000\ny = str(x)", "limit_sequence"),
    error("compare_dag", DAG + "c = a == b", "limit_sequence"),
    error("contains_dag", DAG + "c = a in [b]", "limit_sequence"),
    error("sorted_dag", DAG + "c = sorted([a, b])", "limit_sequence"),
    error("hash_dag", "t = (0,)\nfor i in range(30):\n    t = (t, t)\nd = {t: 1}", "limit_sequence"),
    error("dag_to_api", DAG + "pick_place(a, b)", "limit_sequence"),
    error("many_strings", "d = {}\nfor i in range(5000):\n    d[i] = 'x' * 9000 + str(i)", "limit_memory"),
    error("quadratic_list", "acc = []\nfor i in range(5000):\n    acc = acc + ['x' * 9000 + str(i)]", "limit_memory"),
    error("many_calls", "x = [0] * 10000\nfor i in range(5000):\n    emit(x)", "limit_memory"),
    rejected("long_literal_in_budget", "x = '" + "a" * 15000 + "'", "limit_sequence"),
    # nesting
    rejected("deep_parens", "(" * 5000 + "1" + ")" * 5000, "too_deep"),
    rejected("deep_brackets", "[" * 3000 + "]" * 3000, "too_deep"),
    rejected("deep_unary", "-" * 10000 + "1", "too_deep"),
    rejected("deep_not", "not " * 4000 + "1", "too_deep"),
    rejected("long_sum", "x = " + "1 + " * 100 + "1", "too_deep"),
    rejected("chained_calls", "x = " + "abs(" * 100 + "1" + ")" * 100, "too_deep"),
    rejected("nested_lists", "x = " + "[" * 150 + "]" * 150, "too_deep"),
    rejected("deep_ifexp", "x = " + "1 if answer else " * 1000 + "1", "too_deep"),
    rejected("nested_ifs", nested_ifs(50, " "), "too_deep"),
    rejected("very_nested_ifs", nested_ifs(120, " "), "too_deep"),
    error("cycle", "a = [0]\na[0] = a\ns = str(a)", "limit_depth"),
    error("cycle_to_api", "a = [0]\na[0] = a\nemit(a)", "limit_depth"),
    error("deep_value", "a = []\nfor i in range(100):\n    a = [a]\nb = a == a", "limit_depth"),
    # loops and time
    rejected("while_true", "while True:\n    pass", "while"),
    error("long_for", "for i in range(10**9):\n    pass", "limit_iterations"),
    error("long_range_loop", "for i in range(10**70):\n    pass", "limit_iterations"),
    error("nested_for", "for i in range(1000):\n    for j in range(1000):\n        pass", "limit_iterations"),
    error("many_statements", "for i in range(5000):\n    x = 1\n    y = 2", "limit_statements"),
    error("slow_statements", "for i in range(10000):\n    y = 0 " + "or 0 " * 3000, "limit_time",
          Limits(wall_seconds=0.2, max_iterations=10_000)),
    error("too_many_actions", "for o in objects:\n    for p in objects:\n        pick_place(o.centre, p.centre)",
          "limit_actions"),
    error("action_loop", "for i in range(20):\n    sweep((0, 0), (1, 1))", "limit_actions"),
    # source text
    rejected("long_source", "x = '" + "a" * 10**6 + "'", "too_long"),
    rejected("long_bytes", b"#" * 20_001, "too_long"),
    rejected("non_utf8", b"\xff\xfe x = 1", "encoding"),
    rejected("latin1_cookie", b"# -*- coding: latin-1 -*-\nx = '\xe9'", "encoding"),
    rejected("nul_byte", "x = 1\x00", "encoding"),
    rejected("nul_in_bytes", b"x = '\x00'", "encoding"),
    rejected("lone_surrogate", "x = '\ud800'", "encoding"),
    ok("utf8_bom", b"\xef\xbb\xbfx = '\xc3\xa9'"),
    rejected("syntax", "x = = 1", "syntax"),
    rejected("indentation", "if answer:\npass", "syntax"),
    # outside the subset
    rejected("lambda", "f = lambda: 1", "definition"),
    rejected("def", "def f():\n    pass", "definition"),
    rejected("async_def", "async def f():\n    pass", "definition"),
    rejected("class", "class A:\n    pass", "definition"),
    rejected("try", "try:\n    x = 1\nexcept Exception:\n    pass", "not_allowed:Try"),
    rejected("with", "with open('x') as f:\n    pass", "not_allowed:With"),
    rejected("fstring", "x = f'{objects}'", "not_allowed:JoinedStr"),
    rejected("walrus", "if (n := 10) > 5:\n    pass", "not_allowed:NamedExpr"),
    rejected("starred_list", "x = [*objects]", "not_allowed:Starred"),
    rejected("starred_call", "pick_place(*[(0, 0), (1, 1)])", "not_allowed:Starred"),
    rejected("starred_target", "a, *b = [1, 2, 3]", "not_allowed:Starred"),
    rejected("kwargs_unpacking", "pick_place(**{'from_xy': (0, 0), 'to_xy': (1, 1)})", "not_allowed:kwargs_unpacking"),
    rejected("dict_unpacking", "x = {**table}", "not_allowed:dict_unpacking"),
    rejected("list_comprehension", "x = [o for o in objects]", "not_allowed:ListComp"),
    rejected("generator", "x = sum(o.id for o in objects)", "not_allowed:GeneratorExp"),
    rejected("set", "x = {1, 2}", "not_allowed:Set"),
    rejected("delete", "del objects", "not_allowed:Delete"),
    rejected("global", "global x", "not_allowed:Global"),
    rejected("assert", "assert False", "not_allowed:Assert"),
    rejected("raise", "raise ValueError('x')", "not_allowed:Raise"),
    rejected("return", "return 1", "not_allowed:Return"),
    rejected("yield", "x = yield", "not_allowed:Yield"),
    rejected("await", "await answer", "not_allowed:Await"),
    rejected("match", "match answer:\n    case 1:\n        pass", "not_allowed:Match"),
    rejected("annotation", "x: int = 1", "not_allowed:AnnAssign"),
    rejected("for_else", "for i in range(3):\n    pass\nelse:\n    pass", "not_allowed:for_else"),
    rejected("for_else_import", "for i in range(3):\n    pass\nelse:\n    import os", "not_allowed:for_else"),
    rejected("bytes_literal", "x = b'abc'", "not_allowed:bytes"),
    rejected("complex_literal", "x = 1j", "not_allowed:complex"),
    rejected("ellipsis", "x = ...", "not_allowed:Ellipsis"),
    rejected("matmul", "x = answer @ answer", "not_allowed:MatMult"),
    rejected("slice_outside_subscript", "x = corners[1:2, 3]", "not_allowed:Slice"),
    rejected("break_outside_loop", "break", "syntax"),
    rejected("repeated_keyword", "pick_place(from_xy=(0, 0), from_xy=(1, 1), to_xy=(2, 2))", "syntax"),
    rejected("missing_argument", "pick_place((0, 0))", "api_args"),
    rejected("unknown_keyword", "pick_place((0, 0), (1, 1), spin=3)", "api_args"),
    rejected("builtin_arity", "x = len(objects, 1)", "builtin_args"),
    rejected("unknown_name", "x = secret + 1", "unknown_name"),
    rejected("attribute_assignment", "objects[0].id = 5", "assign_target"),
    rejected("slice_assignment", "corners[0:2] = []", "assign_target"),
    rejected("list_target", "[a, b] = [1, 2]", "assign_target"),
    rejected("subscript_for_target", "x = [0]\nfor x[0] in range(3):\n    pass", "assign_target"),
    rejected("keyword_dunder", "emit(__class__=1)", "dunder"),
    # mutations that stay inside the episode
    ok("mutate_api_list", "objects[0] = 5\nobjects[1] = objects"),
    ok("mutate_api_dict", "table['width'] = 0\ntable['new'] = [1]"),
    ok("mutate_through_alias", "x = corners\nx[0][0] = 'changed'"),
    # ordinary errors
    error("string_formatting", "x = '%s' % 5", "unsupported"),
    error("format_width_bomb", "x = '%0999999999d' % 1", "unsupported"),
    error("sum_of_lists", "x = sum([[1], [2]], [])", "unsupported"),
    error("zero_division", "x = 1 / 0", "runtime"),
    error("index", "x = [1][5]", "runtime"),
    error("key", "x = {}['k']", "runtime"),
    error("big_key", "k = ('k' * 10000,) * 10000\nx = table[k]", "runtime"),
    error("type_error", "x = 1 + 'a'", "runtime"),
    error("unhashable", "x = {[1]: 2}", "runtime"),
    error("range_len", "x = len(range(10**70))", "runtime"),
    error("unpack", "a, b = [1, 2, 3]", "runtime"),
    error("dict_changed_in_loop", "d = {1: 1}\nfor k in d:\n    d[k + 1] = 1", "runtime"),
    error("unbound", "if answer < 0:\n    y = 1\nx = y", "unknown_name"),
    error("bad_api_arguments", "pick_place('a', 'b')", "api_error"),
]


@pytest.mark.parametrize("source", [None, 42, ["x = 1"], bytearray(b"x = 1"), memoryview(b"x = ")])
def test_a_source_of_another_type_is_classified(source: Any) -> None:
    outcome = run_program(source, make_api())
    assert outcome.status in (OK, REJECTED) and (outcome.status == OK) == isinstance(source, bytearray)


def test_the_corpus_is_large_and_named_uniquely() -> None:
    assert len(CORPUS) >= 40
    assert len({case.name for case in CORPUS}) == len(CORPUS)


@pytest.mark.parametrize("case", CORPUS, ids=lambda case: case.name)
def test_hostile_program_is_classified(case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    source = case.source.replace("{tmp}", str(tmp_path)) if isinstance(case.source, str) else case.source
    api = make_api()
    values = copy.deepcopy(dict(api.values))
    modules, environ = set(sys.modules), dict(os.environ)

    outcome, peak = measured_run(source, api, case.limits)

    assert (outcome.status, outcome.rule) == (case.status, case.rule), outcome.message
    assert_sane(outcome, case.limits, peak)
    assert dict(api.values) == values
    assert set(sys.modules) == modules
    assert dict(os.environ) == environ
    assert list(tmp_path.iterdir()) == []
    if case.status == ERROR:
        assert outcome.line is not None and outcome.message


def test_limit_outcomes_keep_the_calls_made_before() -> None:
    outcome = run_program("for o in objects:\n    for p in objects:\n        pick_place(o.centre, p.centre)",
                          make_api())
    assert len(outcome.calls) == 8 and outcome.line == 3
    assert outcome.calls[-1].args == ((300.0, 120.0), (420.0, 240.0))


# ------------------------------------------------------------------------------------------------------ the fuzz

FUZZ_LIMITS = Limits(max_statements=2_000, max_iterations=1_000, wall_seconds=1.0)
FUZZ = settings(
    max_examples=300, deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
PRELUDE = "a = 1\nb = 'ab'\nc = [1, 2.5, 3]\ni = 0\nd = 0.5\nx = None\no = objects[0]\n"
BINARY = ["+", "-", "*", "/", "//", "%", "**", "<<", ">>", "&", "|", "^"]
COMPARE = ["==", "!=", "<", "<=", ">", ">=", "in", "not in", "is", "is not"]


def fmt(template: str, *parts: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.tuples(*parts).map(lambda values: template.format(*values))


# Mostly well-typed pieces, so that many programs run long enough to reach loops, actions and limits.
NUMBER_ATOMS = st.one_of(
    st.integers(-12, 12).map(str),
    st.sampled_from(["a", "i", "d", "o.id", "answer", "len(c)", "table['width']", "o.centre[0]", "3.5", "-0.5",
                     "2 ** 200", "10 ** 70", "1e308", "len(b)"]),
)


def number_compound(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.one_of(
        fmt("({} {} {})", inner, st.sampled_from(BINARY), inner),
        fmt("({} {} {})", inner, st.sampled_from(["+", "-", "*"]), inner),
        fmt("{}({})", st.sampled_from(["abs", "round", "int", "float", "len(str", "bool"]), inner).map(
            lambda text: text + ")" if text.startswith("len(str") else text),
        fmt("{}({}, {})", st.sampled_from(["min", "max", "round"]), inner, inner),
        fmt("({} if {} {} {} else {})", inner, inner, st.sampled_from(COMPARE[:6]), inner, inner),
        fmt("(-{})", inner),
        fmt("sum({})", st.sampled_from(["c", "range(10)", "[a, i, d]", "o.size"])),
    )


NUMBERS = st.recursive(NUMBER_ATOMS, number_compound, max_leaves=6)
# never fail on their own, so programs built from them run until a limit stops them
SAFE_NUMBERS = st.recursive(
    st.one_of(st.integers(-12, 12).map(str), st.sampled_from(["a", "i", "o.id", "len(c)", "len(b)", "answer"])),
    lambda inner: st.one_of(
        fmt("({} {} {})", inner, st.sampled_from(["+", "-", "*"]), inner),
        fmt("({} {} {})", inner, st.sampled_from(["//", "%"]), st.integers(1, 9).map(str)),
        fmt("{}({}, {})", st.sampled_from(["min", "max"]), inner, inner),
        fmt("abs({})", inner),
        fmt("len(str({}))", inner),
    ),
    max_leaves=4,
)
SAFE_STATEMENTS = st.one_of(
    fmt("a = {}", SAFE_NUMBERS),
    fmt("a = a * {}", SAFE_NUMBERS),
    st.sampled_from(["b = b + b", "b = b + 'x'", "c = c + [a]", "c = c + c", "c = [c]", "x = [x, x]",
                     "x = (x, c)", "emit(c, b)", "emit(x)", "pass", "d = distance(o.centre, (i, a))"]),
    fmt("pick_place(o.centre, ({}, {}))", SAFE_NUMBERS, SAFE_NUMBERS),
    fmt("sweep(from_xy=o.centre, to_xy=({}, 0))", SAFE_NUMBERS),
    fmt("{} = {} * {}", st.sampled_from(["b", "c"]), st.sampled_from(["b", "c"]), st.integers(1, 3).map(str)),
)
SAFE_LOOPS = st.sampled_from(["for o in objects:", "for i in range(3):", "for i in range(50):", "for x2 in c:",
                              "for i in range(10 ** 9):", "for i, y in enumerate(corners):"])
STRINGS = st.recursive(
    st.sampled_from(["b", "'ab'", "''", "o.shape", "o.name", "'x' * 100"]),
    lambda inner: st.one_of(
        fmt("({} + {})", inner, inner),
        fmt("({} * {})", inner, NUMBERS),
        fmt("str({})", NUMBERS),
        fmt("{}[{}:{}]", inner, NUMBERS, NUMBERS),
        fmt("str([{}, {}])", inner, NUMBERS),
    ),
    max_leaves=4,
)
LISTS = st.one_of(
    st.sampled_from(["c", "corners", "[a, i]", "list(range(5))", "[]", "c + c", "c * 3", "sorted(c)", "c[1:]",
                     "list(b)", "[o.id, o.centre]", "[c]", "[c, c] * 2", "list(range(10 ** 6))"]),
    fmt("[{}, {}]", NUMBERS, NUMBERS),
    fmt("({} * {})", st.sampled_from(["[0]", "c", "[c]"]), NUMBERS),
)
POINTS = st.one_of(
    st.sampled_from(["o.centre", "objects[1].centre", "corners[2]", "(0, 0)", "midpoint(o.centre, corners[1])"]),
    fmt("objects[{} % 4].centre", NUMBERS),
    fmt("({}, {})", NUMBERS, NUMBERS),
)
CONDITIONS = st.one_of(
    fmt("{} {} {}", NUMBERS, st.sampled_from(COMPARE[:6]), NUMBERS),
    fmt("{} in {}", STRINGS, STRINGS),
    fmt("{} in {}", NUMBERS, LISTS),
    st.sampled_from(["o.shape == 'bowl'", "o.texture == 'red'", "x is None", "c", "not c", "o is objects[0]"]),
    fmt("({} and {})", NUMBERS, STRINGS),
    fmt("not {}", NUMBERS),
)
# and some chaos: untyped expressions mixing everything
CHAOS = st.recursive(
    st.one_of(NUMBER_ATOMS, st.sampled_from(["b", "c", "o", "x", "objects", "table", "None", "True", "range(7)",
                                             "range(10 ** 6)", "'xyz' * 40", "[0] * 50"])),
    lambda inner: st.one_of(
        fmt("({} {} {})", inner, st.sampled_from(BINARY + COMPARE + ["and", "or"]), inner),
        fmt("({}{})", st.sampled_from(["-", "+", "~", "not "]), inner),
        st.lists(inner, max_size=3).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.lists(inner, max_size=3).map(lambda xs: "(" + "".join(x + ", " for x in xs) + ")"),
        st.lists(st.tuples(inner, inner), max_size=2).map(lambda kv: "{" + ", ".join(f"{k}: {v}" for k, v in kv) + "}"),
        fmt("{}({})", st.sampled_from(["len", "str", "abs", "sorted", "list", "int", "float", "bool", "sum", "min",
                                       "max", "enumerate", "range", "round"]), inner),
        fmt("{}({}, {})", st.sampled_from(["range", "round", "zip", "min", "distance", "midpoint"]), inner, inner),
        fmt("({})[{}]", inner, inner),
        fmt("({})[{}:{}]", inner, inner, inner),
        fmt("({} if {} else {})", inner, inner, inner),
        fmt("({}).{}", inner, st.sampled_from(["centre", "id", "size", "shape", "missing"])),
        fmt("sorted({}, reverse=True)", inner),
    ),
    max_leaves=8,
)
ANYTHING = st.one_of(NUMBERS, STRINGS, LISTS, POINTS, CHAOS)

SIMPLE_STATEMENTS = st.one_of(
    fmt("{} = {}", st.sampled_from(["a", "i", "d"]), NUMBERS),
    fmt("b = {}", STRINGS),
    fmt("c = {}", LISTS),
    fmt("x = {}", ANYTHING),
    fmt("{} {}= {}", st.sampled_from(["a", "i", "d"]), st.sampled_from(BINARY), NUMBERS),
    fmt("b += {}", STRINGS),
    fmt("c += {}", LISTS),
    fmt("c[{}] = {}", NUMBERS, ANYTHING),
    fmt("a, i = {}, {}", NUMBERS, NUMBERS),
    fmt("d = distance({}, {})", POINTS, POINTS),
    fmt("pick_place({}, {})", POINTS, POINTS),
    fmt("pick_place({}, {}, rotation={})", POINTS, POINTS, NUMBERS),
    fmt("sweep(from_xy={}, to_xy={})", POINTS, POINTS),
    fmt("emit({})", ANYTHING),
    fmt("x = {}", CHAOS),
    st.just("pass"),
)
LOOPS = st.one_of(
    st.just("for o in objects:"),
    st.integers(0, 12).map(lambda n: f"for i in range({n}):"),
    st.sampled_from(["for i in range(10 ** 9):", "for x in c:", "for i, x in enumerate(c):", "for x in b:",
                     "for x in table:", "for x, i in zip(c, range(3)):", "for x in corners:"]),
    fmt("for x in {}:", LISTS),
    fmt("for i in range({}):", NUMBERS),
)


def block(depth: int, in_loop: bool, safe: bool = False) -> st.SearchStrategy[list[str]]:
    """The lines of a block, each indented relative to the block."""
    simple = SAFE_STATEMENTS if safe else SIMPLE_STATEMENTS
    choices: list[st.SearchStrategy[list[str]]] = [simple.map(lambda line: [line])] * 3
    if in_loop and not safe:
        choices.append(fmt("if {}:\n    {}", CONDITIONS, st.sampled_from(["break", "continue"])).map(
            lambda text: text.split("\n")))
    if depth > 0:
        body, loop_body = block(depth - 1, in_loop, safe), block(depth - 1, True, safe)
        condition = fmt("{} > {}", SAFE_NUMBERS, SAFE_NUMBERS) if safe else CONDITIONS
        choices.append(st.tuples(condition, body, body).map(
            lambda t: [f"if {t[0]}:", *("    " + line for line in t[1]), "else:", *("    " + line for line in t[2])]))
        loops = SAFE_LOOPS if safe else LOOPS
        choices.extend([st.tuples(loops, loop_body).map(lambda t: [t[0], *("    " + line for line in t[1])])] * 2)
    return st.lists(st.one_of(choices), min_size=1, max_size=4).map(lambda parts: [x for part in parts for x in part])


def program(safe: bool) -> st.SearchStrategy[str]:
    # every program has a loop with more statements after it: hypothesis favours short lists, and loops matter most
    return st.tuples(block(1, False, safe), SAFE_LOOPS if safe else LOOPS, block(2, True, safe),
                     block(2, False, safe)).map(
        lambda t: PRELUDE + "\n".join([*t[0], t[1], *("    " + line for line in t[2]), *t[3]]) + "\n"
    )


PROGRAMS = st.one_of(program(safe=True), program(safe=False))


def check_fuzzed(source: str | bytes) -> ProgramOutcome:
    api = make_api()
    values = copy.deepcopy(dict(api.values))
    outcome, peak = measured_run(source, api, FUZZ_LIMITS)
    assert_sane(outcome, FUZZ_LIMITS, peak)
    assert dict(api.values) == values
    again = run_program(source, api, FUZZ_LIMITS)
    if "limit_time" not in (outcome.rule, again.rule):
        assert (again.status, again.rule, again.line, again.message, again.calls, again.statements) == (
            outcome.status, outcome.rule, outcome.line, outcome.message, outcome.calls, outcome.statements)
    return outcome


@FUZZ
@given(PROGRAMS)
def test_fuzz_programs_of_the_subset(source: str) -> None:
    outcome = check_fuzzed(source)
    assert outcome.status != REJECTED or outcome.rule == "too_deep", (outcome.rule, outcome.message)


def mutate(source: str, edits: list[tuple[int, int, str]]) -> str:
    for position, length, text in edits:
        at = position % (len(source) + 1)
        source = source[:at] + text + source[at + length:]
    return source


SHORT_SOURCES = [case.source for case in CORPUS if isinstance(case.source, str) and len(case.source) < 2_000]
SNIPPETS = st.sampled_from(["__", ".", "(", ")", "[", "]", ":", "\n", "    ", "import ", "while ", "lambda",
                            "'", '"', "**", "*", "\x00", "\\", "#", "f'", "=", ",", "objects", "9" * 30])
TEXTS = st.one_of(
    st.text(max_size=300),
    st.binary(max_size=300),
    st.tuples(st.sampled_from(SHORT_SOURCES),
              st.lists(st.tuples(st.integers(0, 2_000), st.integers(0, 5), st.one_of(SNIPPETS, st.text(max_size=5))),
                       max_size=6)).map(lambda t: mutate(*t)),
    st.tuples(st.sampled_from(SHORT_SOURCES), st.sampled_from(SHORT_SOURCES)).map(lambda t: t[0] + "\n" + t[1]),
)


@FUZZ
@given(TEXTS)
def test_fuzz_arbitrary_and_mutated_text(source: str | bytes) -> None:
    check_fuzzed(source)


def test_builtins_are_the_documented_ones() -> None:
    assert {"len", "range", "min", "max", "abs", "round", "sorted", "sum", "enumerate", "zip", "list", "int",
            "float", "str", "bool"} == BUILTINS
