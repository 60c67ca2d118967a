"""The sandbox's counters and bounds at their exact limits: the last allowed step passes, the next one halts."""

from __future__ import annotations

import math
import time

import pytest

from nlap_local.policy.cap.budget import Budget
from nlap_local.policy.cap.limits import DEFAULT_LIMITS, Limits
from nlap_local.policy.cap.outcome import Halt
from nlap_local.policy.cap.values import ObjectView, estimated_bytes


def budget(**limits: float) -> Budget:
    return Budget(Limits(**limits), deadline=math.inf)  # type: ignore[arg-type]


def _raises(step, rule: str, message: str) -> None:
    with pytest.raises(Halt) as caught:
        step()
    assert (caught.value.rule, caught.value.message) == (rule, message)


def test_the_default_limits() -> None:
    assert Limits(20_000, 40, 10_000, 5_000, 8, 10_000, 100_000, 256, 32_000_000, 2.0) == DEFAULT_LIMITS


@pytest.mark.parametrize("name", ["max_depth", "max_statements", "wall_seconds", "max_int_bits"])
def test_a_negative_limit_is_refused_and_zero_is_allowed(name: str) -> None:
    assert getattr(Limits(**{name: 0}), name) == 0
    with pytest.raises(ValueError, match=rf"^Limits\.{name} must be >= 0, got -1$"):
        Limits(**{name: -1})


def test_a_nan_limit_is_refused() -> None:
    with pytest.raises(ValueError, match=r"^Limits\.wall_seconds must be >= 0, got nan$"):
        Limits(wall_seconds=math.nan)


def test_statements_iterations_and_actions_stop_one_past_their_limit() -> None:
    b = budget(max_statements=2, max_iterations=3, max_actions=1)
    b._next_statement()
    b._next_statement()
    assert b.statements == 2
    _raises(b._next_statement, "limit_statements", "ran more than 2 statements")
    for _ in range(3):
        b._next_iteration()
    assert b.iterations == 3
    _raises(b._next_iteration, "limit_iterations", "ran more than 3 loop iterations")
    b._next_action()
    assert b.actions == 1
    _raises(b._next_action, "limit_actions", "more than 1 actions")


def test_the_deadline_is_checked_by_statements_iterations_and_walks() -> None:
    b = Budget(Limits(wall_seconds=0.5), deadline=time.perf_counter() - 1)
    for step in (b._next_statement, b._next_iteration, lambda: b._enter(0), lambda: b._measure([[1]])):
        _raises(step, "limit_time", "ran past 0.5 s")
    assert b.actions == 0
    b._next_action()  # an action is bounded by its count, not the clock
    Budget(Limits(), deadline=time.perf_counter() + 60)._tick()


def test_memory_is_charged_cumulatively_and_halts_strictly_over_the_limit() -> None:
    b = budget(max_alloc_bytes=100)
    b._charge(60)
    b._charge(40)
    assert b.allocated == 100
    _raises(lambda: b._charge(1), "limit_memory", "allocated more than 100 bytes (estimated)")


def test_a_sequence_may_reach_its_limit_but_not_pass_it() -> None:
    b = budget(max_sequence=3, max_alloc_bytes=10_000)
    assert b._new([1, 2, 3]) == [1, 2, 3]
    assert b.allocated == estimated_bytes([1, 2, 3]) == 64 + 3 * 40
    _raises(lambda: b._new("abcd"), "limit_sequence", "a sequence of 4 items, over 3")
    assert b.allocated == 184  # nothing charged for the refused one


def test_integers_are_bounded_in_bits_and_complex_results_are_a_domain_error() -> None:
    b = budget(max_int_bits=8)
    assert b._int(255) == 255 and b._int(-255) == -255 and b._int(2.5e300) == 2.5e300 and b._int(True) is True
    _raises(lambda: b._int(256), "limit_int", "an integer over 8 bits")
    with pytest.raises(ValueError, match=r"^math domain error \(complex result\)$"):
        b._int(1j)


def test_walks_count_parts_and_stop_past_the_node_limit() -> None:
    b = budget(max_value_nodes=6)
    b._measure([1, 2, [3, 4]])  # the list itself, its 3 items and the inner list's 2
    assert b.nodes == 6
    b._measure({"a": [1]})  # the dict, its key and value, the inner list's item
    assert b.nodes == 4
    b._measure(ObjectView(x=1, y=(2, 3)))  # the view, its 2 fields, the tuple's 2 items
    assert b.nodes == 5
    b._measure(1, "text", 2.5)
    assert b.nodes == 0
    _raises(lambda: b._measure([[1, 2, 3], [4]]), "limit_sequence", "a value of more than 6 parts")
    _raises(lambda: b._measure({(1, 2): 3, 4: [5]}), "limit_sequence", "a value of more than 6 parts")


def test_walks_stop_at_the_depth_limit() -> None:
    b = budget(max_depth=3)
    b._measure([[[1]]])
    b._measure({("k", ("k",)): 1})  # a dict's keys and values are one level down, as a list's items
    b._measure({"k": [[1]]})
    _raises(lambda: b._measure([[[[1]]]]), "limit_depth", "a value nested deeper than 3 (or a cycle)")
    _raises(lambda: b._measure({"k": {"k": {"k": {}}}}), "limit_depth", "a value nested deeper than 3 (or a cycle)")
    _raises(lambda: b._measure({("k", ("k", ("k",))): 1}), "limit_depth", "a value nested deeper than 3 (or a cycle)")
    cycle: list = []
    cycle.append(cycle)
    _raises(lambda: b._measure(cycle), "limit_depth", "a value nested deeper than 3 (or a cycle)")


def test_numbers_inside_values_are_held_to_the_bit_limit() -> None:
    b = budget(max_int_bits=8, max_depth=3)
    b._bound_numbers([1, (2, {"k": 255}), ObjectView(v=-255)], 0)
    big = 1 << 8
    for value in ([big], ((big,),), {big: 0}, {"k": big}, ObjectView(v=big), big):
        _raises(lambda v=value: b._bound_numbers(v, 0), "limit_int", "an integer over 8 bits")
    _raises(lambda: b._bound_numbers([[[[1]]]], 0), "limit_depth", "a value nested deeper than 3 (or a cycle)")


def test_an_export_is_a_bounded_deep_copy_with_ranges_made_lists() -> None:
    b = budget(max_value_nodes=20, max_alloc_bytes=10_000, max_sequence=4)
    inner = [1, 2]
    value = {"a": [inner, (3, inner)], ("k", 1): range(3)}
    out = b._export(value)
    assert out == {"a": [[1, 2], (3, [1, 2])], ("k", 1): [0, 1, 2]}
    assert out["a"][0] is not inner and out["a"][1][1] is not inner and type(out["a"][1]) is tuple
    flat = (1, "x")
    assert b._export(flat) is flat
    assert b._export([1, 2]) == [1, 2] and b.nodes == 3
    assert b._export(7) == 7 and b.nodes == 1
    _raises(lambda: b._export(range(5)), "limit_sequence", "a sequence of 5 items, over 4")
    _raises(lambda: b._export([[0] * 4] * 5), "limit_sequence", "a value of more than 20 parts")
    _raises(lambda: b._export({1, 2}), "internal", "sandbox bug: a set value inside the program")


def test_an_export_charges_what_it_makes() -> None:
    b = budget(max_alloc_bytes=10_000)
    b._export([[1], {"k": 2}])
    assert b.allocated == estimated_bytes([1]) + estimated_bytes({"k": 2}) + estimated_bytes([0, 0])
    _raises(lambda: budget(max_alloc_bytes=100)._export([[1], [2]]), "limit_memory",
            "allocated more than 100 bytes (estimated)")
    deep = budget(max_depth=2)
    assert deep._export([[1]]) == [[1]] and deep._export({"k": {"j": 1}}) == {"k": {"j": 1}}
    _raises(lambda: deep._export([[[1]]]), "limit_depth", "a value nested deeper than 2 (or a cycle)")
    assert budget(max_depth=3)._export([[[1], (2,)]]) == [[[1], (2,)]]
    assert budget(max_depth=3)._export({(1, (2,)): [[3]]}) == {(1, (2,)): [[3]]}  # keys and values one level down
    _raises(lambda: deep._export({(1, (2,)): 0}), "limit_depth", "a value nested deeper than 2 (or a cycle)")
    _raises(lambda: deep._export({"k": [[1]]}), "limit_depth", "a value nested deeper than 2 (or a cycle)")


def test_an_export_counts_a_dicts_keys_and_values() -> None:
    b = budget()
    b._export({"a": 1, "b": 2})
    assert b.nodes == 5  # the dict, two keys, two values
    b._export({(1, 2): 3})
    assert b.nodes == 5  # the dict, its key and value, the key's two items
