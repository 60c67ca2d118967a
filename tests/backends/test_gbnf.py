"""The GBNF converter for llama.cpp servers: exact integer ranges, refusal of what it cannot express."""

from __future__ import annotations

import re

import pytest

from nlap_local.backends.errors import ConstraintError
from nlap_local.backends.gbnf import integer_range, schema_to_gbnf
from nlap_local.benchmarks.backends import plan_schema


def as_regex(gbnf: str) -> re.Pattern[str]:
    """The GBNF alternatives of an integer range, as a Python regex (literals, classes and {n} only)."""
    body = re.sub(r'"([^"]*)"', lambda m: re.escape(m.group(1)), gbnf).replace(" ", "")
    return re.compile(f"^({body})$")


@pytest.mark.parametrize("low, high", [(0, 2048), (0, 1024), (-180, 180), (7, 10), (-5, -2), (3, 1234), (0, 0)])
def test_integer_ranges_are_exact(low: int, high: int) -> None:
    pattern = as_regex(integer_range(low, high, "x"))
    for n in range(low - 120, high + 120):
        assert bool(pattern.match(str(n))) == (low <= n <= high), n
    assert not any(pattern.match(s) for s in ("00", "01", "-0", "+1"))


def test_plan_schema_converts() -> None:
    grammar = schema_to_gbnf(plan_schema([3, 5]))
    assert grammar.startswith("root ::=") and '"\\"target_object_id\\": "' in grammar


@pytest.mark.parametrize("schema, message", [
    ({"type": "object", "properties": {"a": {"type": "integer"}}, "required": []}, "must be required"),
    ({"type": "object", "properties": {"a": {"type": "integer"}}, "required": ["a"],
      "additionalProperties": True}, "additionalProperties"),
    ({"type": "string", "pattern": "a+"}, "pattern"),
    ({"not": {"type": "string"}}, "not"),
    ({"type": "integer", "minimum": 3, "maximum": 1}, "minimum > maximum"),
])
def test_what_it_cannot_express_raises(schema: dict[str, object], message: str) -> None:
    with pytest.raises(ConstraintError, match=message):
        schema_to_gbnf(schema)


def test_prefix_items_come_first_then_items_within_the_bounds() -> None:
    grammar = schema_to_gbnf({"type": "array", "prefixItems": [{"enum": [1]}, {"enum": [2]}], "items": {"enum": [3]},
                              "minItems": 1, "maxItems": 4})
    assert grammar.splitlines()[0] == 'root ::= "[" r0 ("," " " r1 ("," " " r2){0,2})? "]"'
    closed = schema_to_gbnf({"type": "array", "prefixItems": [{"enum": [1]}], "items": False, "minItems": 1})
    assert closed.splitlines()[0] == 'root ::= "[" r0 "]"'


def test_the_first_stage_of_our_modes_converts_for_a_server() -> None:
    from nlap_local.policy.plan_rules import PlanRules
    from nlap_local.tasks import get_task
    from tests.policy.helpers import load_fixture

    description, budget = load_fixture("visual_manipulation")
    rules = PlanRules.for_episode(description, get_task("visual_manipulation").facts, budget, anchor="id",
                                  matching="first", reasoning="field")
    grammar = schema_to_gbnf(rules.constraint().schema)
    assert '"\\"matching\\": "' in grammar and '"\\"dragged_obj_1\\": "' in grammar
