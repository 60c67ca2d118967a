"""Failing and not-yet-successful verdicts of tasks 6-9: the other adjective, swapped nouns, wrong twists."""

from __future__ import annotations

import math
import re

import pytest

from nlap_local.sim.vocab import SHAPES
from nlap_local.tasks import get_task
from nlap_local.tasks.goals import Point
from nlap_local.tasks.spec import EpisodeSpec, ObjectSpec

from .verdicts import (
    assert_failed,
    assert_running,
    assert_succeeded,
    distance,
    first_seed,
    fixed_pick,
    flat_base,
    free_point,
    miss,
    missed,
    offset,
    place,
    swapped,
    target,
    teleport,
    turned,
    yaw_off,
)

L1, L4 = "L1", "L4"
MARGIN = 0.01  # how far past (or short of) a tolerance the boundary tests land
YAW_MARGIN = math.radians(3)
INTO_BASE = (("novel_adj", L1), ("novel_noun", L1), ("novel_adj_and_noun", L4))
INTO_BASE_IDS = [name for name, _ in INTO_BASE]




def free(spec: EpisodeSpec, key: str) -> bool:
    return not spec.object_spec(key).fixed


def has_meaning(meaning: str, obj: ObjectSpec, other: ObjectSpec) -> bool:
    """Is `obj` the one the novel adjective describes (shorter, taller, lighter, darker than `other`)?"""
    if meaning in ("shorter", "taller"):
        return (obj.scale[2] < other.scale[2]) == (meaning == "shorter")
    return obj.texture.startswith("dark ") == (meaning == "darker")


def base_defined_first(spec: EpisodeSpec) -> bool:
    return spec.prompt.text.index("{base_obj}") < spec.prompt.text.index("{dragged_obj")


def angle_of(spec: EpisodeSpec) -> float:
    """twist: the hidden angle (each goal's yaw is start yaw - angle)."""
    yaw = spec.goals[0].targets[0].yaw
    assert yaw is not None
    return -yaw


# -- into a base: novel_adj, novel_noun, novel_adj_and_noun --------------------------------------------------
@pytest.mark.parametrize(("name", "level"), INTO_BASE, ids=INTO_BASE_IDS)
def test_a_missed_pick_spends_a_step_and_changes_nothing(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(0, level)
    with task.build(spec) as episode:
        before = episode.poses()
        result = episode.step(action := miss(episode))
        assert_running(result, missed("0 of 1 goals achieved", action))
        assert not result.executed and result.step == 1 and episode.steps_left == spec.step_budget - 1
        assert episode.poses() == before


@pytest.mark.parametrize(("name", "level"), INTO_BASE, ids=INTO_BASE_IDS)
def test_missed_picks_until_the_step_budget_is_used_up_fail(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(0, level)
    with task.build(spec) as episode:
        action = miss(episode)
        results = [episode.step(action) for _ in range(spec.step_budget)]
        for r in results[:-1]:
            assert_running(r, missed("0 of 1 goals achieved", action))
        assert_failed(episode, results[-1], missed(f"step budget of {spec.step_budget} used up", action))


@pytest.mark.parametrize(("name", "level"), INTO_BASE, ids=INTO_BASE_IDS)
def test_moves_that_never_reach_the_base_run_out_of_steps(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(0, level)
    with task.build(spec) as episode:
        here = free_point(episode, "dragged")
        there = free_point(episode, "dragged", avoid=[here])
        results = [place(episode, "dragged", [here, there][i % 2]) for i in range(spec.step_budget)]
        assert all(r.executed for r in results)
        for r in results[:-1]:
            assert_running(r, "0 of 1 goals achieved")
        assert_failed(episode, results[-1], f"step budget of {spec.step_budget} used up")


@pytest.mark.parametrize(("name", "level"), INTO_BASE, ids=INTO_BASE_IDS)
def test_dragged_object_just_outside_the_tolerance_is_not_in_the_base(name: str, level: str) -> None:
    task = get_task(name)
    # a flat base: on a bowl's or container's wall the object would slide off the boundary being tested
    spec = task.sample(first_seed(task, flat_base, level), level)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        base = target(episode)
        result = place(episode, "dragged", offset(episode, base, eps + MARGIN, "dragged"))
        assert eps < distance(episode, "dragged", base) < eps + 2 * MARGIN
        assert_running(result, "0 of 1 goals achieved")
        result = place(episode, "dragged", offset(episode, base, eps - MARGIN, "dragged"))
        assert distance(episode, "dragged", base) < eps
        assert_succeeded(episode, result)


@pytest.mark.parametrize(("name", "level"), INTO_BASE, ids=INTO_BASE_IDS)
def test_dragged_object_leaving_the_workspace_fails(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(0, level)
    with task.build(spec) as episode:
        teleport(episode, "dragged", episode.poses()["dragged"].x, 0.53)
        result = episode.step(action := miss(episode))
        assert_failed(episode, result, missed("'dragged' left the workspace", action))


@pytest.mark.parametrize(("name", "level"), INTO_BASE, ids=INTO_BASE_IDS)
def test_trying_to_pick_the_fixed_base_spends_a_step(name: str, level: str) -> None:
    task = get_task(name)
    spec = task.sample(0, level)
    with task.build(spec) as episode:
        result = episode.step(swapped(episode))
        assert_running(result, fixed_pick("0 of 1 goals achieved", episode))
        assert not result.executed and episode.state.step == 1


@pytest.mark.parametrize(("name", "level", "key"), [
    ("novel_adj", L1, "confusion"), ("novel_noun", L1, "distractor"), ("novel_adj_and_noun", L4, "confusion"),
    ("novel_adj_and_noun", L4, "distractor_1"), ("novel_adj_and_noun", L4, "distractor_2")])
def test_putting_a_distractor_into_the_base_fails(name: str, level: str, key: str) -> None:
    task = get_task(name)
    spec = task.sample(first_seed(task, lambda s: free(s, key), level), level)
    with task.build(spec) as episode:
        result = place(episode, key, target(episode))
        assert_failed(episode, result, f"distractor '{key}' is at the target of 'dragged'")


@pytest.mark.parametrize(("name", "level", "key", "fixed"), [
    ("novel_adj", L1, "confusion", False), ("novel_noun", L1, "distractor", False),
    ("novel_noun", L1, "distractor", True), ("novel_adj_and_noun", L4, "confusion", False),
    ("novel_adj_and_noun", L4, "distractor_1", False), ("novel_adj_and_noun", L4, "distractor_1", True)],
    ids=["novel_adj-confusion", "novel_noun-free", "novel_noun-base", "novel_adj_and_noun-confusion",
         "novel_adj_and_noun-free", "novel_adj_and_noun-base"])
def test_putting_the_dragged_object_onto_a_distractor_fails(name: str, level: str, key: str,
                                                            fixed: bool) -> None:
    task = get_task(name)
    # fixed: the distractor is a base shape, so this is the dragged object in the wrong base
    spec = task.sample(first_seed(task, lambda s: free(s, key) != fixed, level), level)
    with task.build(spec) as episode:
        d = episode.poses()[key]
        result = place(episode, "dragged", Point(d.x, d.y))
        assert_failed(episode, result, f"'dragged' was put onto distractor '{key}'")


# -- novel_adj: the word's meaning ---------------------------------------------------------------------------
@pytest.mark.parametrize("less", [False, True], ids=["plain", "less"])
@pytest.mark.parametrize("meaning", ["shorter", "taller", "lighter", "darker"])
@pytest.mark.parametrize(("name", "level"), [("novel_adj", L1), ("novel_adj_and_noun", L4)])
def test_putting_the_object_with_the_other_adjective_into_the_base_fails(name: str, level: str, meaning: str,
                                                                         less: bool) -> None:
    task = get_task(name)
    seed = first_seed(task, lambda s: (s.param("meaning"), s.param("less")) == (meaning, less), level)
    spec = task.sample(seed, level)
    dragged, confusion = spec.object_spec("dragged"), spec.object_spec("confusion")
    # the instruction names the one with the property, or with "less" the one without it: the other is wrong
    assert has_meaning(meaning, dragged, confusion) is not less
    assert has_meaning(meaning, confusion, dragged) is less
    assert ("less " in spec.prompt.text) is less
    with task.build(spec) as episode:
        result = place(episode, "confusion", target(episode))
        assert_failed(episode, result, "distractor 'confusion' is at the target of 'dragged'")


# -- novel_noun, novel_adj_and_noun: the two nouns -----------------------------------------------------------
@pytest.mark.parametrize(("name", "level"), [("novel_noun", L1), ("novel_adj_and_noun", L4)])
def test_swapped_nouns_the_base_nouns_object_cannot_go_into_the_dragged_nouns_object(name: str,
                                                                                     level: str) -> None:
    task = get_task(name)
    # the base is defined first, so taking the nouns in the order they are defined swaps the two objects
    spec = task.sample(first_seed(task, base_defined_first, level), level)
    dragged_noun = re.search(r"This is a (\w+) \{dragged_obj(?:_1)?\}\.", spec.prompt.text)
    base_noun = re.search(r"This is a (\w+) \{base_obj\}\.", spec.prompt.text)
    assert dragged_noun and base_noun
    assert re.search(rf" {dragged_noun[1]} into (a|the) {base_noun[1]}\.$", spec.prompt.text)
    with task.build(spec) as episode:
        result = episode.step(swapped(episode))
        assert_running(result, fixed_pick("0 of 1 goals achieved", episode))
        assert not result.executed and episode.state.step == 1


# -- twist ---------------------------------------------------------------------------------------------------
def targets_of(spec: EpisodeSpec) -> int:
    return sum(o.key.startswith("target_") for o in spec.objects)


def not_half_turn(spec: EpisodeSpec) -> bool:
    return not math.isclose(angle_of(spec), math.pi)


@pytest.mark.parametrize("sign", [1, -1], ids=["over", "under"])
def test_twist_off_by_more_than_the_tolerance_is_not_success(sign: int) -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 1), L1)
    rot_eps = spec.goals[0].rot_eps
    assert rot_eps is not None
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "target_1", turned(goal, sign * (rot_eps + YAW_MARGIN)))
        assert rot_eps < yaw_off(episode, "target_1", goal) < rot_eps + 2 * YAW_MARGIN
        assert_running(result, "0 of 1 goals achieved")


@pytest.mark.parametrize("sign", [1, -1], ids=["over", "under"])
def test_twist_off_by_less_than_the_tolerance_succeeds(sign: int) -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 1), L1)
    rot_eps = spec.goals[0].rot_eps
    assert rot_eps is not None
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "target_1", turned(goal, sign * (rot_eps - YAW_MARGIN)))
        assert yaw_off(episode, "target_1", goal) < rot_eps
        assert_succeeded(episode, result)


def test_twist_the_wrong_way_or_half_a_turn_off_is_not_success() -> None:
    task = get_task("twist")
    for seed in range(20):
        spec = task.sample(seed, L1)
        assert all(g.symmetry == 2 * math.pi for g in spec.goals)
        assert all(SHAPES[spec.object_spec(g.obj).shape].symmetry == 2 * math.pi for g in spec.goals)
    # a 180 degree twist is the same either way round, so the wrong way needs another angle
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 1 and not_half_turn(s)), L1)
    with task.build(spec) as episode:
        start = episode.poses()["target_1"]
        goal = target(episode)
        wrong_way = place(episode, "target_1", Point(goal.x, goal.y, start.yaw + angle_of(spec)))
        assert_running(wrong_way, "0 of 1 goals achieved")
        half_off = place(episode, "target_1", turned(goal, math.pi))
        assert_running(half_off, "0 of 1 goals achieved")


def test_twist_right_angle_but_moved_past_the_tighter_tolerance_is_not_success() -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 1), L1)
    eps = spec.goals[0].eps
    assert eps == 0.05  # spec 5.9: twist keeps objects within 5 cm, not the usual 10
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "target_1", offset(episode, goal, eps + MARGIN, "target_1"))
        assert eps < distance(episode, "target_1", goal) < eps + 2 * MARGIN
        assert yaw_off(episode, "target_1", goal) < 1e-3
        assert_running(result, "0 of 1 goals achieved")
        result = place(episode, "target_1", offset(episode, goal, eps - MARGIN, "target_1"))
        assert_succeeded(episode, result)


def test_twist_only_one_of_two_targets_twisted_is_not_success_and_the_budget_runs_out() -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 2), L1)
    with task.build(spec) as episode:
        goal = target(episode, 0)
        assert_running(place(episode, "target_1", goal), "1 of 2 goals achieved")
        results = [place(episode, "target_1", goal) for _ in range(spec.step_budget - 1)]
        for r in results[:-1]:
            assert_running(r, "1 of 2 goals achieved")
        assert_failed(episode, results[-1], f"step budget of {spec.step_budget} used up")


def test_twist_turning_a_distractor_instead_is_not_success() -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 1), L1)
    with task.build(spec) as episode:
        d = episode.poses()["distractor_1"]
        result = place(episode, "distractor_1", Point(d.x, d.y, d.yaw - angle_of(spec)))
        assert result.executed
        assert_running(result, "0 of 1 goals achieved")


def test_twist_distractor_put_at_a_targets_start_fails() -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 2), L1)
    with task.build(spec) as episode:
        start = target(episode, 1)
        result = place(episode, "distractor_1", Point(start.x, start.y))
        assert_failed(episode, result, "distractor 'distractor_1' is at the target of 'target_2'")


def test_twist_target_put_onto_a_distractor_at_its_yaw_fails() -> None:
    task = get_task("twist")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        d = episode.poses()["distractor_1"]
        result = place(episode, "target_1", Point(d.x, d.y, d.yaw))
        assert_failed(episode, result, "'target_1' was put onto distractor 'distractor_1'")


def test_twist_target_onto_a_distractor_at_another_yaw_is_no_rule_break() -> None:
    task = get_task("twist")
    spec = task.sample(0, L1)
    rot_eps = spec.goals[0].rot_eps
    assert rot_eps is not None
    with task.build(spec) as episode:
        d = episode.poses()["distractor_1"]
        result = place(episode, "target_1", Point(d.x, d.y, d.yaw + rot_eps + YAW_MARGIN))
        assert distance(episode, "target_1", Point(d.x, d.y)) < 0.01
        assert_running(result, f"0 of {targets_of(spec)} goals achieved")  # spec 5.9: the yaw must match too


def test_twist_target_leaving_the_workspace_fails() -> None:
    task = get_task("twist")
    spec = task.sample(first_seed(task, lambda s: targets_of(s) == 2), L1)
    with task.build(spec) as episode:
        assert_running(place(episode, "target_1", target(episode, 0)), "1 of 2 goals achieved")
        teleport(episode, "target_2", 0.22, episode.poses()["target_2"].y)
        result = episode.step(action := miss(episode))
        assert_failed(episode, result, missed("'target_2' left the workspace", action))


def test_twist_a_missed_pick_spends_a_step_and_the_budget_runs_out() -> None:
    task = get_task("twist")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        action = miss(episode)
        results = [episode.step(action) for _ in range(spec.step_budget)]
        assert not any(r.executed for r in results)
        for r in results[:-1]:
            assert_running(r, missed(f"0 of {targets_of(spec)} goals achieved", action))
        assert_failed(episode, results[-1], missed(f"step budget of {spec.step_budget} used up", action))
