"""Model text -> plan, exactly: each field read as written, and each reason a text is no plan, word for word."""

from __future__ import annotations

import json
from typing import Any

import pytest

from nlap_local.backends.constraint import ReasoningPrefix
from nlap_local.policy.parse import (
    MAX_DEPTH,
    ParsedPlan,
    PlannedAction,
    SpacePoint,
    action_from_dict,
    loads_finite,
    parse_plan,
)

ACTION = {"action_type": "pick_and_place", "target_object_id": 3, "rotation": 90,
          "from": {"x": 1000, "y": 400}, "to": {"x": 1100.5, "y": 450}}
PLANNED = PlannedAction("pick_and_place", 3, 90.0, SpacePoint(1000.0, 400.0), SpacePoint(1100.5, 450.0))
PREFIX = ReasoningPrefix("=== JSON ===", 600)


def text(**body: Any) -> str:
    return json.dumps(body)


def test_an_action_reads_every_field_with_its_type() -> None:
    planned = action_from_dict(ACTION)
    assert planned == PLANNED
    assert type(planned.rotation) is float and type(planned.start.x) is float and type(planned.end.y) is float
    assert type(action_from_dict({**ACTION, "target_object_id": 3.0}).target_object_id) is int


def test_an_action_writes_back_the_plan_json_it_came_from() -> None:
    assert PLANNED.to_dict() == {"action_type": "pick_and_place", "target_object_id": 3, "rotation": 90.0,
                                 "from": {"x": 1000.0, "y": 400.0}, "to": {"x": 1100.5, "y": 450.0}}


def test_the_field_mode_reads_reasoning_then_actions() -> None:
    plan = parse_plan(text(reasoning=["look", "move"], actions=[ACTION, ACTION]), None)
    assert plan == ParsedPlan(("look", "move"), (PLANNED, PLANNED))
    assert plan.valid and not plan.done
    assert parse_plan(text(reasoning="one step", actions=[ACTION]), None).reasoning == ("one step",)
    assert parse_plan(text(reasoning=[1, None], actions=[ACTION]), None).reasoning == ("1", "None")
    assert parse_plan(text(actions=[ACTION]), None) == ParsedPlan((), (PLANNED,))


def test_the_prefix_mode_reads_the_text_before_the_delimiter_as_reasoning() -> None:
    raw = "  first  \n\n second\n=== JSON ===" + text(actions=[ACTION])
    assert parse_plan(raw, PREFIX) == ParsedPlan(("first", "second"), (PLANNED,))
    # the reasoning field is only read in field mode: in prefix mode it is a key the schema refuses
    plan = parse_plan("r=== JSON ===" + text(reasoning=["x"], actions=[ACTION]), PREFIX)
    assert plan.reasoning == ("r",) and plan.error is not None and "Additional properties" in plan.error
    assert parse_plan(text(actions=[ACTION]), PREFIX) == ParsedPlan(
        (), (), "no delimiter '=== JSON ===' between reasoning and JSON")
    assert parse_plan("=== JSON ===" + text(actions=[ACTION]), PREFIX) == ParsedPlan((), (PLANNED,))


def test_the_first_delimiter_ends_the_reasoning() -> None:
    body = text(actions=[ACTION])
    plan = parse_plan("a=== JSON ===" + body + "=== JSON ===", PREFIX)
    assert plan == ParsedPlan(("a",), (), f"not valid JSON: Extra data at char {len(body)}")


def test_invalid_json_says_what_and_where() -> None:
    assert parse_plan('{"actions": [}', None).error == "not valid JSON: Expecting value at char 13"
    assert parse_plan("a\n=== JSON ===\n{", PREFIX) == ParsedPlan(
        ("a",), (), "not valid JSON: Expecting property name enclosed in double quotes at char 2")


@pytest.mark.parametrize(("literal", "error"), [
    ("NaN", "not valid JSON: NaN is not a JSON number"),
    ("-Infinity", "not valid JSON: -Infinity is not a JSON number"),
    ("1e400", "not valid JSON: number 1e400 is out of range"),
    ("1" * 400, f"not valid JSON: number {'1' * 40}... is out of range"),
])
def test_numbers_no_float_holds_are_named(literal: str, error: str) -> None:
    raw = text(reasoning=["r"], actions=[ACTION]).replace('"rotation": 90', f'"rotation": {literal}')
    assert parse_plan(raw, None) == ParsedPlan((), (), error)


def test_a_number_literal_is_cut_in_its_message() -> None:
    with pytest.raises(ValueError, match=r"^number 1{40} is out of range$"):
        loads_finite("1" * 300 + "e99")
    assert loads_finite("[1.5, -2, 1e308]") == [1.5, -2, 1e308]


def test_an_integer_past_pythons_digit_limit_is_no_plan() -> None:
    error = parse_plan(text(actions=[ACTION]).replace("90", "9" * 5000), None).error
    assert error is not None and error.startswith("not valid JSON: Exceeds the limit (4300 digits)")
    assert len(error) == len("not valid JSON: ") + 120


def test_depth_is_allowed_up_to_its_limit() -> None:
    assert MAX_DEPTH == 16
    nested = "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1)  # inside the plan object: 16 levels
    at_limit = parse_plan(text(reasoning=["r"], actions=[ACTION]).replace('["r"]', nested), None)
    assert at_limit.valid and at_limit.reasoning == ("[" * (MAX_DEPTH - 2) + "]" * (MAX_DEPTH - 2),)
    deeper = parse_plan("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), None)
    assert deeper == ParsedPlan((), (), "not a plan: the JSON nests deeper than 16 levels")
    wrapped = parse_plan('{"a": ' + "[" * MAX_DEPTH + "]" * MAX_DEPTH + "}", None)
    assert wrapped.error == "not a plan: the JSON nests deeper than 16 levels"
    in_dict = parse_plan('{"a": ' + '{"b": ' * (MAX_DEPTH - 1) + "1" + "}" * MAX_DEPTH, None)
    assert in_dict.error is not None and "nests deeper" not in in_dict.error
    too_deep = parse_plan("[" * 100_000 + "]" * 100_000, None)
    assert too_deep == ParsedPlan((), (), "not valid JSON: nested too deeply to decode")


def test_the_matching_table_is_read_apart_and_must_be_an_object() -> None:
    table = {"dragged_obj": 3}
    plan = parse_plan(text(matching=table, reasoning=["r"], actions=[ACTION]), None)
    assert plan == ParsedPlan(("r",), (PLANNED,), matching=table)
    assert parse_plan(text(matching=[3], actions=[ACTION]), None) == ParsedPlan(
        (), (), "the matching table is not an object")
    assert parse_plan(text(matching=table, actions=[]), None) == ParsedPlan(
        (), (), "does not match the plan schema at actions: [] should be non-empty", matching=table)
    assert parse_plan(text(matching=None, actions=[ACTION]), None) == ParsedPlan((), (PLANNED,))


def test_a_schema_problem_names_where_it_is() -> None:
    assert parse_plan(text(actions=[]), None).error == (
        "does not match the plan schema at actions: [] should be non-empty")
    bad = parse_plan(text(actions=[{**ACTION, "rotation": "90"}]), None)
    assert bad.error == "does not match the plan schema at actions/0/rotation: '90' is not of type 'number'"
    assert parse_plan("[1]", None).error == "does not match the plan schema at the top: [1] is not of type 'object'"
    assert parse_plan("[1]", PREFIX) == ParsedPlan((), (), "no delimiter '=== JSON ===' between reasoning and JSON")


def test_an_empty_plan_is_done_only_where_allowed() -> None:
    done = parse_plan(text(reasoning=["all placed"], actions=[]), None, allow_empty=True)
    assert done == ParsedPlan(("all placed",), ()) and done.done and not done.valid
    assert parse_plan(text(actions=[ACTION]), None, allow_empty=True) == ParsedPlan((), (PLANNED,))
    assert not parse_plan(text(actions=[]), None).done
    # allowing empty plans for one call leaves the schema of the next as it was
    assert parse_plan(text(actions=[]), None).error == "does not match the plan schema at actions: [] should be non-empty"


def test_points_know_whether_they_are_in_the_space() -> None:
    assert SpacePoint(0, 0).in_range and SpacePoint(2048, 1024).in_range
    assert not SpacePoint(-0.5, 10).in_range and not SpacePoint(10, 1024.5).in_range
    assert not SpacePoint(2048.5, 10).in_range and not SpacePoint(10, -1).in_range
