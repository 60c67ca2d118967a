"""Lazy registries: ids and aliases, close-name suggestions for unknown names, and lazy imports."""

from __future__ import annotations

import json
import re

import pytest

from nlap_local.core.errors import UnknownNameError
from nlap_local.core.registry import LazyRegistry, closest, load_attr, unknown_name

CODECS = LazyRegistry("codec", {"json_dumps": "json:dumps", "json_loads": "json:loads", "base64": "base64:b64encode"},
                      aliases={"dumps": "json_dumps", "b64": "base64"})


def test_closest_ranks_the_best_match_first() -> None:
    assert closest("rotat", ["rearrange", "rotate", "twist"]) == ["rotate"]
    assert closest("same_colour", ["same_shape", "same_texture", "same_color"])[0] == "same_color"


def test_closest_finds_a_long_id_from_a_short_or_misspelt_start() -> None:
    ids = ["smollm2-135m-instruct-q4_1", "gemma3-270m-q4_k_m", "qwen2.5-coder-0.5b-instruct-q4_k_m"]
    assert closest("smolm2", ids) == ["smollm2-135m-instruct-q4_1"]
    assert closest("qwen2.5-coder", ids) == ["qwen2.5-coder-0.5b-instruct-q4_k_m"]


def test_closest_returns_at_most_n_and_nothing_for_unrelated_names() -> None:
    assert closest("task1", [f"task{i}" for i in range(10)], n=2) == ["task1", "task0"]
    assert closest("zzzzzz", ["rotate", "twist"]) == []


def test_unknown_name_lists_the_table_and_suggests() -> None:
    error = unknown_name("task", "rotat", ["twist", "rotate", "rearrange"])
    assert isinstance(error, UnknownNameError) and error.exit_code == 2 and error.name == "rotat"
    assert str(error) == "Unknown task 'rotat'. Known: rearrange, rotate, twist. Did you mean 'rotate'?"


def test_unknown_name_without_a_close_one_has_no_hint() -> None:
    error = unknown_name("describer", "zzzzzz", ["ground_truth", "noisy"])
    assert error.hint is None and str(error) == "Unknown describer 'zzzzzz'. Known: ground_truth, noisy."


def test_a_long_table_is_counted_instead_of_listed() -> None:
    error = unknown_name("seed", "x", [f"name{i:02d}" for i in range(21)])
    assert "Known: 21 names." in str(error)
    assert "Known: name00" in str(unknown_name("seed", "x", [f"name{i:02d}" for i in range(20)]))


def test_a_registry_maps_ids_and_aliases_to_targets() -> None:
    assert sorted(CODECS) == ["base64", "json_dumps", "json_loads"]  # aliases are not entries of their own
    assert len(CODECS) == 3
    assert CODECS["dumps"] == CODECS["json_dumps"] == "json:dumps"
    assert CODECS.canonical("b64") == "base64" and CODECS.canonical("json_loads") == "json_loads"


def test_membership_and_get_see_ids_and_aliases_and_never_raise() -> None:
    assert "json_dumps" in CODECS and "dumps" in CODECS and "zzz" not in CODECS and 3 not in CODECS
    assert CODECS.get("b64") == CODECS["base64"] and CODECS.get("zzz") is None


def test_a_registry_loads_its_targets_on_demand() -> None:
    assert CODECS.load("dumps") is json.dumps
    assert CODECS.load("json_loads") is json.loads


def test_an_unknown_registry_name_suggests_ids_and_aliases() -> None:
    with pytest.raises(UnknownNameError) as err:
        CODECS.canonical("json_dump")
    assert err.value.name == "json_dump"
    assert "Unknown codec 'json_dump'. Known: b64, base64, dumps, json_dumps, json_loads." in str(err.value)
    assert "Did you mean 'json_dumps'" in str(err.value)
    with pytest.raises(UnknownNameError, match="Did you mean 'b64'"):
        CODECS["b6"]


def test_an_entry_registered_for_a_block_is_the_last_one_until_the_block_ends() -> None:
    with CODECS.registered("json_dump", "json:dump"):
        assert list(CODECS)[-1] == "json_dump" and CODECS.load("json_dump") is json.dump
        with pytest.raises(ValueError, match="codec name 'dumps' is already registered"), \
                CODECS.registered("dumps", "json:dumps"):
            pass
    assert "json_dump" not in CODECS and len(CODECS) == 3


def test_a_name_used_as_id_and_alias_is_refused() -> None:
    with pytest.raises(ValueError, match=r"codec names used both as id and alias: \['a'\]"):
        LazyRegistry("codec", {"a": "json:dumps"}, aliases={"a": "a"})


def test_an_alias_to_nothing_is_refused() -> None:
    with pytest.raises(ValueError, match=re.escape("codec aliases point at unknown ids: {'old': 'gone'}")):
        LazyRegistry("codec", {"a": "json:dumps"}, aliases={"old": "gone"})


def test_load_attr_needs_module_and_attribute() -> None:
    assert load_attr("json:dumps") is json.dumps
    with pytest.raises(ValueError, match="must look like 'module:attr'"):
        load_attr("json.dumps")
    with pytest.raises(AttributeError):
        load_attr("json:no_such_function")
    with pytest.raises(ModuleNotFoundError):
        load_attr("nlap_local.no_such_module:x")
