"""Fuzzed model output: arbitrary and adversarial text always ends as a classified outcome, never a crash."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nlap_local.benchmarks import fuzz
from nlap_local.eval.audit import actuator
from nlap_local.eval.benches import get_bench
from nlap_local.policy.execute import NO_VALID_PLAN, OUT_OF_BOUNDS, REASONS, Actuator, to_action
from nlap_local.policy.parse import MAX_DEPTH, ParsedPlan, PlannedAction, SpacePoint, parse_plan

CLASSIFIED = {*REASONS, "success"}
FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def episodes() -> list[fuzz.FuzzEpisode]:
    return fuzz.load_episodes()


def plan_text(action: dict[str, Any]) -> str:
    return json.dumps({"reasoning": ["r"], "actions": [action]})


def action(**overrides: Any) -> dict[str, Any]:
    base = {"action_type": "pick_and_place", "target_object_id": 1, "rotation": 0,
            "from": {"x": 1000, "y": 400}, "to": {"x": 1100, "y": 450}}
    return {**base, **overrides}


# --- the fixes, one test each -----------------------------------------------------------------------------

@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400", "-1e999", "1" * 400, "1" * 5000])
def test_non_finite_and_unrepresentable_numbers_are_no_plan(literal: str) -> None:
    text = plan_text(action()).replace('"rotation": 0', f'"rotation": {literal}')
    plan = parse_plan(text, None)
    assert not plan.valid and plan.error is not None and plan.error.startswith("not valid JSON")


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 900, 100_000])
def test_deeply_nested_json_is_no_plan(depth: int) -> None:
    for text in ("[" * depth + "]" * depth, '{"reasoning": ' + "[" * depth + "]" * depth + ', "actions": []}'):
        plan = parse_plan(text, None)
        assert not plan.valid and plan.error is not None
        assert "deeply" in plan.error or "deeper" in plan.error


def test_a_plan_at_its_normal_depth_still_parses() -> None:
    plan = parse_plan(plan_text(action(rotation=1e300)), None)  # huge but finite: a float holds it
    assert plan.valid and plan.actions[0].rotation == 1e300


@pytest.mark.parametrize("x", [1e300, -1e300, 1e200])
def test_a_point_too_far_to_map_is_clamped_not_nan(x: float) -> None:
    planned = PlannedAction("pick_and_place", 1, 0.0, SpacePoint(x, 1e300), SpacePoint(1000.0, 400.0))
    act, clipped = to_action(planned)
    assert clipped and all(math.isfinite(v) for v in (act.start.x, act.start.y, act.end.x, act.end.y))


def test_a_huge_coordinate_executes_as_out_of_bounds(episodes: list[fuzz.FuzzEpisode]) -> None:
    ep = episodes[0]
    target = ep.scene_ids[0]
    plan = parse_plan(plan_text(action(target_object_id=target, **{"from": {"x": 1e300, "y": 5}})), None)
    with get_bench("kit").open(ep.task, ep.level, ep.seed) as built:
        outcome = actuator(built).execute(plan, ep.description.id_to_segm)
    assert outcome.reason == OUT_OF_BOUNDS
    start = outcome.steps[0].action.start
    assert math.isfinite(start.x) and math.isfinite(start.y)


def test_invalid_plan_needs_no_episode() -> None:
    outcome = Actuator(None).execute(ParsedPlan((), (), "x"), {})  # type: ignore[arg-type]
    assert outcome.reason == NO_VALID_PLAN


# --- fuzzing --------------------------------------------------------------------------------------------------

def assert_classified(result: fuzz.CaseResult) -> None:
    assert result.outcome in CLASSIFIED, result.error
    assert result.check_crash is None, result.check_crash  # the backends' own constraint check classifies too


@FUZZ
@given(kind=st.sampled_from(fuzz.KINDS), seed=st.integers(0, 2**32), which=st.integers(0, 1))
def test_generated_adversarial_texts_end_classified(episodes: list[fuzz.FuzzEpisode], kind: str, seed: int,
                                                    which: int) -> None:
    ep = episodes[which]
    text, mode = fuzz.generate(random.Random(seed), ep, kind)
    assert_classified(fuzz.run_case(ep, text, mode, kind))


JSON_SCALARS = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20)
JSON_VALUES = st.recursive(JSON_SCALARS, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)
NUMBERS = st.integers(-(10**400), 10**400) | st.floats() | JSON_VALUES
POINTS = st.fixed_dictionaries({"x": NUMBERS, "y": NUMBERS}) | JSON_VALUES
ACTIONS = st.fixed_dictionaries({"action_type": st.sampled_from(["pick_and_place", "sweep", "x"]) | JSON_VALUES,
                                 "target_object_id": NUMBERS, "rotation": NUMBERS, "from": POINTS, "to": POINTS})


@FUZZ
@given(actions=st.lists(ACTIONS | JSON_VALUES, max_size=12), reasoning=JSON_VALUES, which=st.integers(0, 1),
       cut=st.none() | st.integers(0, 400))
def test_plan_shaped_json_with_any_values_ends_classified(episodes: list[fuzz.FuzzEpisode], actions: list[Any],
                                                          reasoning: Any, which: int, cut: int | None) -> None:
    text = json.dumps({"reasoning": reasoning, "actions": actions}, allow_nan=True)
    assert_classified(fuzz.run_case(episodes[which], text if cut is None else text[:cut], "field"))


@FUZZ
@given(raw=st.binary(max_size=300), errors=st.sampled_from(["replace", "surrogateescape"]),
       mode=st.sampled_from(["field", "prefix"]))
def test_arbitrary_bytes_decoded_as_a_backend_would_end_classified(episodes: list[fuzz.FuzzEpisode], raw: bytes,
                                                                   errors: str, mode: str) -> None:
    assert_classified(fuzz.run_case(episodes[0], raw.decode("utf-8", errors=errors), mode))


def test_the_runner_counts_every_case_and_reaches_success(episodes: list[fuzz.FuzzEpisode]) -> None:
    report = fuzz.run(2 * len(fuzz.KINDS), seed=3, episodes=episodes)
    assert report.cases == 2 * len(fuzz.KINDS) and not report.crashes and not report.check_crashes
    assert sum(report.outcomes.values()) == report.cases and set(report.outcomes) <= CLASSIFIED
    assert report.by_kind == {k: 2 for k in fuzz.KINDS}
    assert NO_VALID_PLAN in report.outcomes and report.executed > 0


def test_the_oracle_text_succeeds_through_the_fuzz_path(episodes: list[fuzz.FuzzEpisode]) -> None:
    for ep in episodes:
        text = json.dumps({"reasoning": ["r"], "actions": list(ep.oracle_actions)})
        assert fuzz.run_case(ep, text).outcome == "success"


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=300)


def test_bench_fuzz_cli() -> None:
    out = nlap("bench", "fuzz", "--cases", "14", "--seed", "1", "--json")
    assert out.returncode == 0, out.stderr
    document = json.loads(out.stdout)
    assert document["cases"] == 14 and document["crashes"] == 0
    assert sum(document["outcomes"].values()) == 14
    bad = nlap("bench", "fuzz", "--cases", "0")
    assert bad.returncode == 1 and "at least 1" in bad.stderr and "Traceback" not in bad.stderr


def test_importing_the_fuzz_module_does_not_import_pybullet() -> None:
    code = "import sys, nlap_local.benchmarks.fuzz; sys.exit('pybullet' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
