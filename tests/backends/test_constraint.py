"""The output constraint on plain strings: valid plans pass, each kind of invalid plan is refused."""

from __future__ import annotations

import json

import pytest

from nlap_local.backends.constraint import (
    OutputConstraint,
    ReasoningPrefix,
    schema_problem,
    with_reasoning_field,
)
from nlap_local.backends.errors import ConstraintError, OutputValidationError
from nlap_local.benchmarks.backends import plan_schema


def action(**changes: object) -> dict[str, object]:
    base: dict[str, object] = {"action_type": "pick_and_place", "target_object_id": 3, "rotation": 0,
                               "from": {"x": 400, "y": 300}, "to": {"x": 1500, "y": 700}}
    base.update(changes)
    return base


@pytest.fixture
def constraint() -> OutputConstraint:
    return OutputConstraint.from_schema(plan_schema([3, 5, 7], max_actions=2))


def test_valid_plan_parses(constraint: OutputConstraint) -> None:
    text = json.dumps({"actions": [action(), action(action_type="sweep", target_object_id=7)]})
    parsed = constraint.parse(text)
    assert parsed.value["actions"][1]["action_type"] == "sweep"
    assert parsed.reasoning == ""


@pytest.mark.parametrize("plan, where", [
    ({"actions": [action(action_type="throw")]}, "action_type"),  # bad enum
    ({"actions": [action(target_object_id=4)]}, "target_object_id"),  # id not in the scene
    ({"actions": [action(**{"to": {"x": 2049, "y": 10}})]}, "to/x"),  # coordinate out of range
    ({"actions": [action(**{"from": {"x": 10, "y": -1}})]}, "from/y"),
    ({"actions": [{k: v for k, v in action().items() if k != "rotation"}]}, "actions/0"),  # missing field
    ({"actions": [action(speed=3)]}, "actions/0"),  # extra field
    ({"actions": [action(), action(), action()]}, "actions"),  # too many actions
    ({"actions": []}, "actions"),  # too few
    ({"actions": [action(rotation=12.5)]}, "rotation"),  # not an integer
])
def test_invalid_plans_are_refused(constraint: OutputConstraint, plan: dict[str, object], where: str) -> None:
    with pytest.raises(OutputValidationError) as caught:
        constraint.parse(json.dumps(plan))
    assert caught.value.kind == "schema"
    assert where in str(caught.value)


def test_not_json_is_classified(constraint: OutputConstraint) -> None:
    with pytest.raises(OutputValidationError) as caught:
        constraint.parse('{"actions": [')
    assert caught.value.kind == "invalid_json"
    parsed, error = constraint.check("nope")
    assert parsed is None and error is not None and error.kind == "invalid_json"


def test_reasoning_prefix_splits_at_first_delimiter() -> None:
    c = OutputConstraint.from_schema(plan_schema([3]), reasoning=ReasoningPrefix("\nPLAN:\n", max_chars=100))
    text = "The block is at the left.\nPLAN:\n" + json.dumps({"actions": [action()]})
    parsed = c.parse(text)
    assert parsed.reasoning == "The block is at the left."
    assert parsed.value["actions"][0]["target_object_id"] == 3
    with pytest.raises(OutputValidationError) as caught:
        c.parse(json.dumps({"actions": [action()]}))
    assert caught.value.kind == "no_delimiter"
    assert 'suffix="\\nPLAN:\\n"' in c.lark_grammar() and "{0,100}" in c.lark_grammar()


def test_reasoning_field_comes_first_and_is_required() -> None:
    schema = with_reasoning_field(plan_schema([3]), max_steps=3, max_step_chars=20)
    assert list(schema["properties"]) == ["reasoning", "actions"]
    c = OutputConstraint.from_schema(schema)
    c.parse(json.dumps({"reasoning": ["pick it up"], "actions": [action()]}))
    for bad in ({"actions": [action()]}, {"reasoning": ["x" * 21], "actions": [action()]},
                {"reasoning": ["a", "b", "c", "d"], "actions": [action()]}):
        with pytest.raises(OutputValidationError):
            c.parse(json.dumps(bad))


def test_malformed_schema_raises_at_construction() -> None:
    with pytest.raises(ConstraintError, match="not a valid JSON Schema"):
        OutputConstraint.from_schema({"type": "intger"})
    with pytest.raises(ConstraintError):
        ReasoningPrefix("   ")


@pytest.mark.parametrize(("schema", "problem"), [
    ({"type": "objekt"}, "'objekt' is not valid under any of the given schemas (at type)"),
    ({"minItems": -1}, "-1 is less than the minimum of 0 (at minItems)"),
    ({"type": "string", "pattern": "("}, "'(' is not a 'regex' (at pattern)"),   # only jsonschema checks a regex
    ({"exclusiveMinimum": True}, "True is not of type 'number' (at exclusiveMinimum)"),   # draft 4's form
    ({"properties": {"a": {"required": "a"}}}, "'a' is not of type 'array' (at properties/a/required)"),
])
def test_schema_problem_names_what_is_wrong_and_where(schema: dict[str, object], problem: str) -> None:
    assert schema_problem(json.dumps(schema)) == problem


def test_schema_problem_passes_the_plan_schemas() -> None:
    schema = with_reasoning_field(plan_schema([3, 5, 7], max_actions=2), max_steps=3, max_step_chars=20)
    assert schema_problem(json.dumps(schema)) is None
    assert schema_problem(json.dumps({"type": "string", "pattern": "^[a-z]+$"})) is None


def test_constraint_is_hashable_and_keeps_key_order() -> None:
    a = OutputConstraint.from_schema({"type": "object", "properties": {"z": {}, "a": {}}})
    b = OutputConstraint.from_schema({"type": "object", "properties": {"z": {}, "a": {}}})
    assert a == b and hash(a) == hash(b)
    assert list(a.schema["properties"]) == ["z", "a"]


@pytest.mark.parametrize("text", [
    '{"actions": [' * 5000 + "]}" * 5000,                  # nesting deep enough to exhaust the recursion limit
    '{"actions": [], "n": ' + "9" * 5000 + "}",            # past Python's integer digit limit
    '{"actions": [{"rotation": NaN}]}',                     # not JSON, though Python's decoder allows it
    '{"actions": [{"rotation": -Infinity}]}',
])
def test_unusable_json_is_classified_not_raised(constraint: OutputConstraint, text: str) -> None:
    parsed, error = constraint.check(text)
    assert parsed is None and error is not None and error.kind == "invalid_json"
