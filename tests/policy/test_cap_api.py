"""The code-as-policies API: the 17 example programs solve their episodes, ids are inferred, API_DOC tells the truth."""

from __future__ import annotations

import ast
import io
import json
import math
import re
import tokenize
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from nlap_local.eval.examples import path_of
from nlap_local.perception.description import (
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)
from nlap_local.policy.cap.api import (
    ACTIONS,
    API_DOC,
    FIELDS,
    HELPERS,
    NO_TARGET,
    VALUES,
    actions_from_calls,
    episode_api,
    oracle_program,
)
from nlap_local.policy.cap.sandbox import (
    BUILTINS,
    DEFAULT_LIMITS,
    ERROR,
    OK,
    REJECTED,
    ApiCall,
    ObjectView,
    run_program,
)
from nlap_local.policy.prompts import prompts_dir
from nlap_local.tasks import TASK_IDS
from tests.policy.test_cap_sandbox import measured_run

# Tasks whose goals are tested all at once: the example program may move the objects in another order.
ANY_ORDER = frozenset({"same_shape", "same_texture", "rearrange", "twist"})
# Sweeps: the program computes its end point from the line and the bounds, the oracle from its own spots.
SWEEPS = frozenset({"sweep_without_exceeding", "sweep_without_touching"})
SWEEP_START_NEAR = 8  # LLM units: the program's start point and the oracle's (one front-image pixel)
SWEEP_END_NEAR = 40  # and their end points (2-3 cm on the table)


def cap_dir(task: str) -> Path:
    return prompts_dir() / "cap" / "examples" / task


def program_of(task: str) -> str:
    return (cap_dir(task) / "program.py").read_text(encoding="utf-8")


def reasoning_of(task: str) -> list[str]:
    return (cap_dir(task) / "reasoning.txt").read_text(encoding="utf-8").splitlines()


def with_reasoning(task: str) -> str:
    """The "with reasoning" form: the reasoning as a # comment block above the program."""
    return "".join(f"# {line}\n" for line in reasoning_of(task)) + program_of(task)


@dataclass(frozen=True)
class Built:
    task: str
    level: str
    seed: int
    description: EpisodeDescription
    stored: dict[str, Any]
    oracle: Any  # eval.perfect.OraclePlan


@pytest.fixture(scope="module")
def built() -> dict[str, Built]:
    """Every example's episode, rebuilt from its seed and level as examples.generate does (built once)."""
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.perfect import oracle_plan
    from nlap_local.perception import describe

    out = {}
    for task_id in TASK_IDS:
        stored = json.loads(path_of(task_id).read_text(encoding="utf-8"))
        seed, level = int(stored["seed"]), stored["level"]
        with get_bench("kit").open(task_id, level, seed) as episode:
            description = describe(episode.view, privileged=episode.privileged)
            oracle = oracle_plan(episode.privileged, description, episode.view.facts.primitive)
        assert description.to_text() == stored["description"], f"{task_id}: the example's episode changed"
        out[task_id] = Built(task_id, level, seed, description, stored, oracle)
    return out


def run_actions(source: str, description: EpisodeDescription) -> tuple[dict[str, Any], ...]:
    outcome = run_program(source, episode_api(description))
    assert outcome.ok, (outcome.rule, outcome.line, outcome.message)
    return actions_from_calls(outcome.calls, description)


def solves(b: Built, actions: tuple[dict[str, Any], ...]) -> bool:
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.perfect import solves as perfect_solves

    return perfect_solves(get_bench("kit"), b.task, b.level, b.seed, actions, b.description.id_to_segm)


def near(p: dict[str, int], q: dict[str, int], limit: float) -> bool:
    return math.dist((p["x"], p["y"]), (q["x"], q["y"])) <= limit


# ------------------------------------------------------------------------------------------- the examples


def test_all_seventeen_cap_examples_exist() -> None:
    folders = sorted(p.name for p in (prompts_dir() / "cap" / "examples").iterdir() if p.is_dir())
    assert folders == sorted(TASK_IDS)
    for task in TASK_IDS:
        assert (cap_dir(task) / "program.py").is_file() and (cap_dir(task) / "reasoning.txt").is_file()


@pytest.mark.parametrize("task", TASK_IDS)
def test_example_program_solves_its_episode(task: str, built: dict[str, Built]) -> None:
    b = built[task]
    actions = run_actions(program_of(task), b.description)
    assert solves(b, actions)
    expected = [dict(a) for a in b.stored["actions"]]
    if task in SWEEPS:
        assert len(actions) == len(expected)
        for got, want in zip(actions, expected, strict=True):
            assert (got["action_type"], got["target_object_id"], got["rotation"]) == (
                want["action_type"], want["target_object_id"], want["rotation"])
            assert near(got["from"], want["from"], SWEEP_START_NEAR)
            assert near(got["to"], want["to"], SWEEP_END_NEAR)
    elif task in ANY_ORDER:
        key = json.dumps
        assert sorted(map(key, actions)) == sorted(map(key, expected))
    else:
        assert list(actions) == expected


@pytest.mark.parametrize("task", TASK_IDS)
def test_reasoning_as_comments_gives_the_same_actions(task: str, built: dict[str, Built]) -> None:
    description = built[task].description
    assert run_actions(with_reasoning(task), description) == run_actions(program_of(task), description)


@pytest.mark.parametrize("task", TASK_IDS)
def test_example_files_keep_their_shape(task: str, built: dict[str, Built]) -> None:
    lines = reasoning_of(task)
    assert 3 <= len(lines) <= 7
    assert all(line.strip() == line and line and len(line) <= 200 for line in lines)
    assert not any(line.startswith(("#", "-")) for line in lines)  # the condition adds the "# "
    source = program_of(task)
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    assert not [t.string for t in tokens if t.type == tokenize.COMMENT], "program.py has no comments"


@pytest.mark.parametrize("task", TASK_IDS)
def test_example_program_copies_no_coordinate(task: str, built: dict[str, Built]) -> None:
    """A general program reads positions from images and scene: no number in it is a described coordinate."""
    numbers = {node.value for node in ast.walk(ast.parse(program_of(task)))
               if isinstance(node, ast.Constant) and type(node.value) in (int, float)}
    coordinates = {c for o in built[task].description.objects if o.position is not None
                   for c in (o.position.x, o.position.y)}
    assert not numbers & coordinates


# ------------------------------------------------------------------------------------------ perfect text


@pytest.mark.parametrize("task", TASK_IDS)
def test_oracle_program_reproduces_the_example_plan(task: str, built: dict[str, Built]) -> None:
    b = built[task]
    expected = tuple(dict(a) for a in b.stored["actions"])
    assert run_actions(oracle_program(expected), b.description) == expected


@pytest.mark.parametrize("task", TASK_IDS)
def test_oracle_program_of_the_oracle_plan_reaches_the_ceiling(task: str, built: dict[str, Built]) -> None:
    """The perfect-text CaP form of the oracle's own plan: the same plan back, ids included, and it solves."""
    b = built[task]
    plan = b.oracle
    actions = run_actions(oracle_program(plan.actions), b.description)
    assert actions == plan.actions
    assert solves(b, actions)


def test_oracle_program_writes_literal_calls() -> None:
    plan = (
        {"action_type": "pick_and_place", "target_object_id": 3, "rotation": 0,
         "from": {"x": 12, "y": 34}, "to": {"x": 2048, "y": 1024}},
        {"action_type": "pick_and_place", "target_object_id": 3, "rotation": -150,
         "from": {"x": 0, "y": 0}, "to": {"x": 5, "y": 6}},
        {"action_type": "pick_and_place", "target_object_id": 3, "rotation": 180,
         "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 4}},
        {"action_type": "sweep", "target_object_id": 3, "rotation": 0,
         "from": {"x": 700, "y": 100}, "to": {"x": 710, "y": 500}},
    )
    text = oracle_program(plan)
    assert text == ("pick_place([12, 34], [2048, 1024])\n"
                    "pick_place([0, 0], [5, 6], rotation=-150)\n"
                    "pick_place([1, 2], [3, 4], rotation=180)\n"
                    "sweep([700, 100], [710, 500])\n")
    description = scene_of(ObjectDescription(3, "block", "red", Point(10, 30), Extent(40, 40)))
    assert run_actions(text, description) == plan
    assert oracle_program(()) == ""


@pytest.mark.parametrize("action", [
    {"action_type": "pick_and_place", "rotation": 0, "from": {"x": 1.5, "y": 2}, "to": {"x": 3, "y": 4}},
    {"action_type": "pick_and_place", "rotation": 0, "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 1025}},
    {"action_type": "pick_and_place", "rotation": -180, "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 4}},
    {"action_type": "pick_and_place", "rotation": 30.5, "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 4}},
    {"action_type": "sweep", "rotation": 10, "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 4}},
    {"action_type": "push", "rotation": 0, "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 4}},
    {"action_type": "sweep", "rotation": 0, "from": [1, 2], "to": {"x": 3, "y": 4}},
])
def test_oracle_program_refuses_what_it_cannot_reproduce(action: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match="action 1"):
        oracle_program([{"target_object_id": 1, **action}])


# ------------------------------------------------------------------------------------------ validation

BLOCK = ObjectDescription(5, "block", "red", Point(400, 300), Extent(100, 120))
BOWL = ObjectDescription(6, "bowl", "blue", Point(1000, 500), Extent(400, 320))
PICTURED = ObjectDescription(1, "block", "red", None, Extent(136, 200))


def scene_of(*objects: ObjectDescription, prompt: str = "Put the {dragged_obj} into the {base_obj}.",
             pictures: tuple[ImageDescription, ...] | None = None) -> EpisodeDescription:
    if pictures is None:
        pictures = (ImageDescription("dragged_obj", "object", (PICTURED,)),)
    return EpisodeDescription(prompt, pictures, ImageDescription("environment", "scene", tuple(objects)))


def outcome_of(source: str, description: EpisodeDescription | None = None) -> Any:
    return run_program(source, episode_api(description or scene_of(BLOCK, BOWL)))


@pytest.mark.parametrize(("source", "words"), [
    ("pick_place(scene[0], [10, 10])", "not an object: pass its .center"),
    ("pick_place(images['dragged_obj'][0].center, [10, 10])", "has no position"),
    ("pick_place([1, 2, 3], [10, 10])", "point [x, y] of two numbers"),
    ("pick_place('1, 2', [10, 10])", "point [x, y] of two numbers"),
    ("pick_place([True, 2], [10, 10])", "from_xy's x must be a number"),
    ("pick_place([float('nan'), 2], [10, 10])", "finite"),
    ("pick_place([10, 10], [2049, 10])", "outside the picture"),
    ("pick_place([10, -1], [10, 10])", "outside the picture"),
    ("pick_place([10, 10], [10, 10], rotation=400)", "-360 to 360"),
    ("pick_place([10, 10], [10, 10], rotation='30')", "rotation must be a number"),
    ("sweep([10, 10], {'x': 1, 'y': 2})", "to_xy must be a point"),
    ("find(scene, shape=3)", "shape must be a string"),
    ("find(scene[0])", "a list of objects"),
    ("match(scene, scene)", "obj must be one object"),
    ("nearest(scene, None)", "has no position"),
    ("distance([0, 0], 'far')", "q must be a point"),
    ("offset([0, 0], 1, None)", "dy must be a number"),
])
def test_the_api_refuses_bad_arguments_with_a_clear_message(source: str, words: str) -> None:
    outcome = outcome_of(source)
    assert (outcome.status, outcome.rule) == (ERROR, "api_error")
    assert words in outcome.message
    assert outcome.actions == ()


def test_edge_points_and_numbers_are_fine() -> None:
    outcome = outcome_of("pick_place((0, 0), [2048, 1024.0], rotation=-360)\nsweep([0.5, 1], [2047.5, 1023])")
    assert outcome.ok and len(outcome.actions) == 2
    assert actions_from_calls(outcome.calls, scene_of(BLOCK, BOWL))[0]["rotation"] == 0


def test_helpers_compute_what_api_doc_says() -> None:
    source = (
        "reds = find(scene, texture='red')\nbowls = find(scene, shape='bowl', texture='blue')\n"
        "every = find(scene)\nnone = find(scene, shape='bowl', texture='red')\n"
        "same = match(images['dragged_obj'][0], scene)\nlost = match(scene[1], images['dragged_obj'])\n"
        "close = nearest(scene, [900, 450])\nempty = nearest([], [0, 0])\n"
        "d = distance([0, 0], [3, 4])\nm = midpoint([0, 0], (3, 5))\no = offset([1, 2], -1, 0.5)\n"
        "pick_place(same.center, close.center)\n"
        "pick_place([len(reds), len(bowls)], [len(every) + len(none), d])\n"
        "pick_place(m, o)\n"
        "pick_place([1, 1], [1, 1], rotation=0 if lost is None and empty is None else 7)\n"
    )
    outcome = outcome_of(source)
    assert outcome.ok, outcome.message
    args = [call.args for call in outcome.actions]
    assert args[0] == ([400, 300], [1000, 500])
    assert args[1] == ([1, 1], [2, 5.0])
    assert args[2] == ([1.5, 2.5], [0, 2.5])
    assert outcome.actions[3].kwargs == {"rotation": 0}


def test_values_are_the_description_as_plain_objects() -> None:
    description = scene_of(BLOCK, ObjectDescription(7, "letter M", "olive", Point(8, 9), Extent(1, 2), 244))
    api = episode_api(description)
    assert tuple(api.values) == VALUES == ("prompt", "images", "scene")
    assert tuple(api.functions) == ACTIONS + HELPERS and api.actions == set(ACTIONS) == {"pick_place", "sweep"}
    assert api.values["prompt"] == "Put the {dragged_obj} into the {base_obj}."
    assert api.values["images"] == {"dragged_obj": [ObjectView(id=1, shape="block", texture="red", center=None,
                                                               width=136, height=200, rotation=None)]}
    assert api.values["scene"][1].as_dict() == {"id": 7, "shape": "letter M", "texture": "olive", "center": [8, 9],
                                                "width": 1, "height": 2, "rotation": 244}
    assert tuple(api.values["scene"][0].as_dict()) == FIELDS


def test_a_program_cannot_change_the_scene() -> None:
    description = scene_of(BLOCK, BOWL)
    api = episode_api(description)
    before = [o.as_dict() for o in api.values["scene"]]
    source = (
        "first = scene[0]\nc = first.center\nc[0] = 5\nscene[0] = scene[1]\nimages['dragged_obj'] = []\n"
        "more = scene + scene\nscene = []\n"
    )
    assert run_program(source, api).ok
    assert [o.as_dict() for o in api.values["scene"]] == before
    again = run_program("pick_place(scene[0].center, images['dragged_obj'][0].center or [0, 0])", api)
    assert again.ok and again.actions[0].args == ([400, 300], [0, 0])
    rejected = run_program("scene[0].center = [1, 1]", api)
    assert (rejected.status, rejected.rule) == (REJECTED, "assign_target")
    with pytest.raises(AttributeError):
        api.values["scene"][0].center = [1, 1]


def test_an_error_message_describes_a_huge_argument_without_printing_it() -> None:
    # 9 x 10,000 references to one 10,000-character string: cheap to make, close to a gigabyte as one repr
    source = 's = "a" * 10000\nx = [s] * 10000\ny = [x] * 9\nfind([y])\n'
    outcome, peak = measured_run(source, episode_api(scene_of(BLOCK, BOWL)), DEFAULT_LIMITS)
    assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "api_error", 4)
    assert "not [a list of 9 items]" in outcome.message
    assert outcome.seconds < 0.5 and peak < 4_000_000


def test_api_results_are_held_to_the_programs_integer_bound() -> None:
    # offset of integers adds them exactly: doubling a point in a loop gains one bit a turn
    source = "p = [1, 1]\nfor i in range(1100):\n    p = offset(p, p[0], p[1])\n"
    outcome = outcome_of(source)
    assert (outcome.status, outcome.rule, outcome.line) == (ERROR, "limit_int", 3)
    assert outcome.message == f"an integer over {DEFAULT_LIMITS.max_int_bits} bits"
    assert max(call.args[0][0].bit_length() for call in outcome.calls) == DEFAULT_LIMITS.max_int_bits
    assert outcome_of("p = offset([2 ** 255, 0], 2 ** 255 - 1, 0)").ok  # 256 bits, as a program may compute


# ------------------------------------------------------------------------------------------- id inference


def calls_of(source: str, description: EpisodeDescription) -> tuple[ApiCall, ...]:
    outcome = run_program(source, episode_api(description))
    assert outcome.ok, outcome.message
    return outcome.calls


def ids_of(source: str, *objects: ObjectDescription) -> list[int]:
    description = scene_of(*objects)
    return [a["target_object_id"] for a in actions_from_calls(calls_of(source, description), description)]


LETTER = ObjectDescription(8, "letter A", "red", Point(1000, 560), Extent(120, 110))
HEART = ObjectDescription(9, "heart", "green", Point(1180, 500), Extent(100, 100))


def test_the_target_is_the_object_nearest_to_the_pick_point() -> None:
    assert ids_of("pick_place([420, 290], [10, 10])\npick_place([1170, 520], [10, 10])", BLOCK, HEART) == [5, 9]


def test_a_point_near_no_object_still_names_the_nearest_one() -> None:
    """No cut-off: nothing moves there, so the executor says nothing_picked, as for an NLaP plan."""
    assert ids_of("pick_place([2000, 1000], [10, 10])", BLOCK, HEART) == [9]


def test_fixed_objects_are_passed_over() -> None:
    # the letter lies in the bowl: a pick at the bowl's centre can only lift the letter
    assert ids_of("pick_place([1000, 500], [10, 10])", BOWL, LETTER, BLOCK) == [8]
    assert ids_of("pick_place([1000, 500], [10, 10])", BOWL) == [6]  # nothing else is described
    assert ids_of("pick_place([1000, 500], [10, 10])") == [NO_TARGET]


def test_an_object_is_followed_to_where_the_program_put_it() -> None:
    source = "pick_place([400, 300], [1180, 500])\npick_place([1180, 500], [50, 50])\npick_place([50, 50], [9, 9])"
    assert ids_of(source, BLOCK, HEART) == [5, 5, 5]  # the block lies on the heart, then far from both
    # inside the outline of an object put down, though another centre is nearer: it lies on top
    assert ids_of("pick_place([400, 300], [1000, 520])\npick_place([1000, 575], [9, 9])", BLOCK, LETTER) == [5, 5]
    # a swept object lies somewhere along its push
    source = "sweep([390, 280], [700, 280])\nsweep([650, 281], [650, 800])"
    assert ids_of(source, BLOCK, ObjectDescription(11, "block", "red", Point(655, 320), Extent(100, 120))) == [5, 5]


def test_actions_from_calls_writes_planner_actions() -> None:
    description = scene_of(BLOCK, BOWL)
    calls = calls_of("find(scene)\npick_place([400.4, 299.6], (1000, 500), rotation=330)\n"
                     "sweep(from_xy=[1, 2], to_xy=[3, 4])\npick_place([400, 300], [400, 300], -190.2)", description)
    assert actions_from_calls(calls, description) == (
        {"action_type": "pick_and_place", "target_object_id": 5, "rotation": -30,
         "from": {"x": 400, "y": 300}, "to": {"x": 1000, "y": 500}},
        {"action_type": "sweep", "target_object_id": 5, "rotation": 0, "from": {"x": 1, "y": 2}, "to": {"x": 3, "y": 4}},
        {"action_type": "pick_and_place", "target_object_id": 5, "rotation": 170,
         "from": {"x": 400, "y": 300}, "to": {"x": 400, "y": 300}},
    )
    assert list(actions_from_calls(calls, description)[0]) == ["action_type", "target_object_id", "rotation",
                                                                "from", "to"]


def test_actions_from_calls_refuses_calls_the_api_refuses() -> None:
    description = scene_of(BLOCK)
    helper = ApiCall("find", ([],), {}, 1, False)
    assert actions_from_calls((helper,), description) == ()
    for call in (ApiCall("pick_place", ([5000, 1], [1, 1]), {}, 1, True),
                 ApiCall("pick_place", ([1, 1],), {}, 1, True),
                 ApiCall("sweep", ([1, 1], [2, 2]), {"rotation": 5}, 1, True),
                 ApiCall("push", ([1, 1], [2, 2]), {}, 1, True)):
        with pytest.raises(ValueError):
            actions_from_calls((call,), description)


def test_a_program_missing_its_object_fails_as_an_nlap_plan_would(built: dict[str, Built]) -> None:
    from nlap_local.eval.audit import actuator
    from nlap_local.eval.benches import get_bench
    from nlap_local.policy.execute import NOTHING_PICKED, TASK_CHECK_FAILED
    from nlap_local.policy.parse import ParsedPlan, action_from_dict

    b = built["visual_manipulation"]  # red block 3 at (1661, 625), cyan bowl 4 at (871, 656), letter M 5
    for source, target, reason in (
        ("pick_place([60, 60], [871, 656])", 5, NOTHING_PICKED),  # the bare table: the nearest object, M
        ("pick_place([871, 656], [1661, 625])", 5, NOTHING_PICKED),  # the fixed bowl: passed over
        ("pick_place([774, 259], [871, 656])", 5, TASK_CHECK_FAILED),  # the distractor put into the base
    ):
        actions = run_actions(source, b.description)
        assert actions[0]["target_object_id"] == target
        with get_bench("kit").open(b.task, b.level, b.seed) as episode:
            outcome = actuator(episode).execute(ParsedPlan((), tuple(action_from_dict(a) for a in actions)),
                                                b.description.id_to_segm)
        assert outcome.reason == reason, outcome.detail


# ------------------------------------------------------------------------------------------------ API_DOC


def doc_section(title: str, end: str) -> list[str]:
    """The first word of each indented entry line between `title` and `end`."""
    text = API_DOC[API_DOC.index(title):API_DOC.index(end)]
    return [m.group(1) for m in re.finditer(r"^  ([a-z_]+)", text, re.MULTILINE)]


def test_api_doc_lists_exactly_what_episode_api_provides() -> None:
    api = episode_api(scene_of(BLOCK))
    assert doc_section("Values:", "Every object has") == list(api.values)
    assert doc_section("Every object has", "Positions:") == list(FIELDS)
    assert list(api.values["scene"][0].as_dict()) == list(FIELDS)
    listed = doc_section("Actions", "Helpers:") + doc_section("Helpers:", "The language:")
    assert sorted(listed) == sorted(api.functions)
    called = set(re.findall(r"(?<![.\w])([a-z_]+)\(", API_DOC))
    assert called == set(api.functions)
    for name in BUILTINS:
        assert re.search(rf"\b{name}\b", API_DOC[API_DOC.index("The language:"):]), name


def test_api_doc_signatures_are_the_functions_signatures() -> None:
    import inspect

    api = episode_api(scene_of(BLOCK))
    for name, fn in api.functions.items():
        params = inspect.signature(fn).parameters.values()
        text = ", ".join(p.name if p.default is p.empty else f"{p.name}={p.default!r}" for p in params)
        assert re.search(rf"^  {re.escape(f'{name}({text})')}  ", API_DOC, re.MULTILINE), (name, text)


def test_api_doc_tells_the_truth_about_the_subset() -> None:
    api = episode_api(scene_of(BLOCK))
    assert run_program("xs = []\nxs = xs + [1]\nok = 'red' in prompt or len(xs) == 1", api).status == OK
    assert run_program("xs = []\nxs.append(1)", api).rule == "method_call"
    assert run_program("words = prompt.split()", api).rule == "method_call"
    assert run_program("xs = [o for o in scene]", api).status == REJECTED
    assert run_program("print(prompt)", api).rule == "unknown_function"
    two = episode_api(scene_of(BLOCK, BOWL))
    assert run_program("s = sorted(scene)", two).status == ERROR  # objects do not sort, as the doc says
