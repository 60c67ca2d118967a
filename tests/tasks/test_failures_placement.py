"""Failing and not-yet-successful verdicts of tasks 1-5: wrong objects, misses, rule breaks, budgets."""

from __future__ import annotations

import math

import pytest

from nlap_local.env.actions import Action, PlanarPose
from nlap_local.sim.vocab import SHAPES
from nlap_local.tasks import get_task
from nlap_local.tasks.goals import Point
from nlap_local.tasks.spec import EpisodeSpec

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

L1 = "L1"
MARGIN = 0.01  # how far past (or short of) a tolerance the boundary tests land
YAW_MARGIN = math.radians(3)
INTO_BASE = ("visual_manipulation", "scene_understanding")
ALL = (*INTO_BASE, "rotate", "rearrange", "rearrange_then_restore")




def free_distractor(spec: EpisodeSpec) -> bool:
    return not spec.object_spec("distractor").fixed


def dragged_count(spec: EpisodeSpec) -> int:
    return sum(o.key.startswith("dragged_") for o in spec.objects)


def angle_of(spec: EpisodeSpec) -> float:
    """rotate: the stated angle (the goal's yaw is start yaw - angle)."""
    yaw = spec.goals[0].targets[0].yaw
    assert yaw is not None
    return -yaw


def conflicting(spec: EpisodeSpec) -> bool:
    """rearrange: the distractor starts on a target (the oracle-only goal clears it)."""
    return any(g.oracle_only for g in spec.goals)


# -- rules every task here shares ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
def test_a_missed_pick_spends_a_step_and_changes_nothing(name: str) -> None:
    task = get_task(name)
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        before = episode.poses()
        action = miss(episode)
        result = episode.step(action)
        agent_goals = sum(not g.oracle_only for g in spec.goals)
        assert_running(result, missed(f"0 of {agent_goals} goals achieved", action))
        assert not result.executed and result.step == 1 and episode.steps_left == spec.step_budget - 1
        assert episode.poses() == before


@pytest.mark.parametrize("name", ALL)
def test_missed_picks_until_the_step_budget_is_used_up_fail(name: str) -> None:
    task = get_task(name)
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        action = miss(episode)
        results = [episode.step(action) for _ in range(spec.step_budget)]
        agent_goals = sum(not g.oracle_only for g in spec.goals)
        for r in results[:-1]:
            assert_running(r, missed(f"0 of {agent_goals} goals achieved", action))
        assert_failed(episode, results[-1], missed(f"step budget of {spec.step_budget} used up", action))
        assert results[-1].step == spec.step_budget == task.oracle_max_steps + 2


# -- into a base: visual_manipulation, scene_understanding ---------------------------------------------------
@pytest.mark.parametrize("name", INTO_BASE)
def test_dragged_object_just_outside_the_tolerance_is_not_in_the_base(name: str) -> None:
    task = get_task(name)
    # a flat base: on a bowl's or container's wall the object would slide off the boundary being tested
    spec = task.sample(first_seed(task, flat_base), L1)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        base = target(episode)
        result = place(episode, "dragged", offset(episode, base, eps + MARGIN, "dragged"))
        assert eps < distance(episode, "dragged", base) < eps + 2 * MARGIN
        assert_running(result, "0 of 1 goals achieved")
        result = place(episode, "dragged", offset(episode, base, eps - MARGIN, "dragged"))
        assert distance(episode, "dragged", base) < eps
        assert_succeeded(episode, result)


def test_an_action_outside_the_action_box_spends_a_step() -> None:
    task = get_task("visual_manipulation")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        before = episode.poses()
        result = episode.step(Action(PlanarPose(*episode.pick_point("dragged")), PlanarPose(0.8, 0.0)))
        assert_running(result, "0 of 1 goals achieved (point (0.800, 0.000) is outside the action box "
                               "x 0.25..0.75, y -0.5..0.5)")
        assert not result.executed and episode.state.step == 1 and episode.poses() == before


@pytest.mark.parametrize("name", INTO_BASE)
def test_dragged_object_leaving_the_workspace_fails(name: str) -> None:
    task = get_task(name)
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        teleport(episode, "dragged", 0.78, episode.poses()["dragged"].y)
        result = episode.step(action := miss(episode))
        assert_failed(episode, result, missed("'dragged' left the workspace", action))


@pytest.mark.parametrize("name", INTO_BASE)
def test_trying_to_pick_the_fixed_base_spends_a_step(name: str) -> None:
    task = get_task(name)
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        result = episode.step(swapped(episode))
        assert_running(result, fixed_pick("0 of 1 goals achieved", episode))
        assert not result.executed and episode.state.step == 1


@pytest.mark.parametrize("name", INTO_BASE)
def test_moves_that_never_reach_the_base_run_out_of_steps(name: str) -> None:
    task = get_task(name)
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        here = free_point(episode, "dragged")
        there = free_point(episode, "dragged", avoid=[here])
        results = [place(episode, "dragged", [here, there][i % 2]) for i in range(spec.step_budget)]
        assert all(r.executed for r in results)
        for r in results[:-1]:
            assert_running(r, "0 of 1 goals achieved")
        assert_failed(episode, results[-1], f"step budget of {spec.step_budget} used up")


@pytest.mark.parametrize("name", INTO_BASE)
def test_putting_a_free_distractor_into_the_base_fails(name: str) -> None:
    task = get_task(name)
    # scene_understanding: the seed's distractor is the dragged-type one (same texture, another shape)
    spec = task.sample(first_seed(task, free_distractor), L1)
    with task.build(spec) as episode:
        result = place(episode, "distractor", target(episode))
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged'")


@pytest.mark.parametrize("name", INTO_BASE)
def test_putting_the_dragged_object_onto_a_free_distractor_fails(name: str) -> None:
    task = get_task(name)
    spec = task.sample(first_seed(task, free_distractor), L1)
    with task.build(spec) as episode:
        d = episode.poses()["distractor"]
        result = place(episode, "dragged", Point(d.x, d.y))
        assert_failed(episode, result, "'dragged' was put onto distractor 'distractor'")


@pytest.mark.parametrize("name", INTO_BASE)
def test_putting_the_dragged_object_into_the_wrong_base_fails(name: str) -> None:
    task = get_task(name)
    # the distractor is a fixed base: for scene_understanding the base's shape in another texture
    spec = task.sample(first_seed(task, lambda s: not free_distractor(s)), L1)
    if name == "scene_understanding":
        assert spec.object_spec("distractor").shape == spec.object_spec("base").shape
    with task.build(spec) as episode:
        d = episode.poses()["distractor"]
        result = place(episode, "dragged", Point(d.x, d.y))
        assert_failed(episode, result, "'dragged' was put onto distractor 'distractor'")


# -- rotate --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sign", [1, -1], ids=["over", "under"])
def test_rotate_turn_off_by_more_than_the_tolerance_is_not_success(sign: int) -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    rot_eps = spec.goals[0].rot_eps
    assert rot_eps is not None
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "dragged", turned(goal, sign * (rot_eps + YAW_MARGIN)))
        assert rot_eps < yaw_off(episode, "dragged", goal) < rot_eps + 2 * YAW_MARGIN
        assert_running(result, "0 of 1 goals achieved")


@pytest.mark.parametrize("sign", [1, -1], ids=["over", "under"])
def test_rotate_turn_off_by_less_than_the_tolerance_succeeds(sign: int) -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    rot_eps = spec.goals[0].rot_eps
    assert rot_eps is not None
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "dragged", turned(goal, sign * (rot_eps - YAW_MARGIN)))
        assert yaw_off(episode, "dragged", goal) < rot_eps
        assert_succeeded(episode, result)


def test_rotate_half_a_turn_off_is_not_success_since_no_rotate_shape_is_symmetric() -> None:
    task = get_task("rotate")
    for seed in range(20):
        spec = task.sample(seed, L1)
        assert spec.goals[0].symmetry == 2 * math.pi
        assert SHAPES[spec.object_spec("dragged").shape].symmetry == 2 * math.pi
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "dragged", turned(goal, math.pi))
        assert_running(result, "0 of 1 goals achieved")


def test_rotate_right_angle_but_moved_past_the_tolerance_is_not_success() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        goal = target(episode)
        result = place(episode, "dragged", offset(episode, goal, eps + MARGIN, "dragged"))
        assert eps < distance(episode, "dragged", goal) < eps + 2 * MARGIN
        assert yaw_off(episode, "dragged", goal) < 1e-3
        assert_running(result, "0 of 1 goals achieved")
        result = place(episode, "dragged", offset(episode, goal, eps - MARGIN, "dragged"))
        assert_succeeded(episode, result)


def test_rotate_turning_the_distractor_instead_is_not_success() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        d = episode.poses()["distractor"]
        result = place(episode, "distractor", Point(d.x, d.y, d.yaw - angle_of(spec)))
        assert result.executed
        assert_running(result, "0 of 1 goals achieved")


def test_rotate_distractor_put_at_the_dragged_objects_start_fails() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        start = target(episode)
        assert_running(place(episode, "dragged", free_point(episode, "dragged")), "0 of 1 goals achieved")
        result = place(episode, "distractor", Point(start.x, start.y))
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged'")


def test_rotate_dragged_object_put_onto_the_distractor_at_its_yaw_fails() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        d = episode.poses()["distractor"]
        result = place(episode, "dragged", Point(d.x, d.y, d.yaw))
        assert_failed(episode, result, "'dragged' was put onto distractor 'distractor'")


def test_rotate_dragged_object_onto_the_distractor_at_another_yaw_is_no_rule_break() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    rot_eps = spec.goals[0].rot_eps
    assert rot_eps is not None
    with task.build(spec) as episode:
        d = episode.poses()["distractor"]
        result = place(episode, "dragged", Point(d.x, d.y, d.yaw + rot_eps + YAW_MARGIN))
        assert distance(episode, "dragged", Point(d.x, d.y)) < 0.01
        assert_running(result, "0 of 1 goals achieved")  # spec 5.3: "onto" means within 0.1 m *and* 15 deg


def test_rotate_dragged_object_leaving_the_workspace_fails() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        teleport(episode, "dragged", episode.poses()["dragged"].x, -0.53)
        result = episode.step(action := miss(episode))
        assert_failed(episode, result, missed("'dragged' left the workspace", action))


def test_rotate_wrong_turns_until_the_step_budget_is_used_up_fail() -> None:
    task = get_task("rotate")
    spec = task.sample(0, L1)
    with task.build(spec) as episode:
        goal = target(episode)
        results = [place(episode, "dragged", turned(goal, math.pi / 2)) for _ in range(spec.step_budget)]
        assert all(r.executed for r in results)
        for r in results[:-1]:
            assert_running(r, "0 of 1 goals achieved")
        assert_failed(episode, results[-1], f"step budget of {spec.step_budget} used up")


# -- rearrange -----------------------------------------------------------------------------------------------
def test_rearrange_only_some_objects_placed_is_not_success_and_the_budget_runs_out() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 3), L1)
    with task.build(spec) as episode:
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 3 goals achieved")
        assert_running(place(episode, "dragged_2", target(episode, 1)), "2 of 3 goals achieved")
        here = free_point(episode, "dragged_1")
        results = [place(episode, "dragged_1", here) for _ in range(spec.step_budget - 2)]
        for r in results[:-1]:
            assert_running(r, "2 of 3 goals achieved")  # goals stay achieved once met (spec 5.0)
        assert_failed(episode, results[-1], f"step budget of {spec.step_budget} used up")


def test_rearrange_objects_swapped_onto_each_others_targets_is_not_success() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    with task.build(spec) as episode:
        assert_running(place(episode, "dragged_1", target(episode, 1)), "0 of 2 goals achieved")
        assert_running(place(episode, "dragged_2", target(episode, 0)), "0 of 2 goals achieved")


def test_rearrange_object_just_outside_the_tolerance_is_not_placed() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        goal = target(episode, 0)
        result = place(episode, "dragged_1", offset(episode, goal, eps + MARGIN, "dragged_1"))
        assert eps < distance(episode, "dragged_1", goal) < eps + 2 * MARGIN
        assert_running(result, "0 of 2 goals achieved")
        result = place(episode, "dragged_1", offset(episode, goal, eps - MARGIN, "dragged_1"))
        assert distance(episode, "dragged_1", goal) < eps
        assert_running(result, "1 of 2 goals achieved")


def test_rearrange_placing_the_object_while_the_distractor_still_sits_on_its_target_fails() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, conflicting), L1)
    with task.build(spec) as episode:
        # the goal is met by this step and the distractor rule broken by it: failure wins
        result = place(episode, "dragged_1", target(episode, 0))
        assert distance(episode, "dragged_1", target(episode, 0)) < spec.goals[0].eps
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged_1'")


def test_rearrange_distractor_cleared_to_its_oracle_spot_is_no_rule_break() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, conflicting), L1)
    clear = next(i for i, g in enumerate(spec.goals) if g.oracle_only)
    with task.build(spec) as episode:
        # the oracle-only goal neither counts for the agent nor is a target the distractor must keep off
        assert_running(place(episode, "distractor", target(episode, clear)), "0 of 1 goals achieved")
        assert_succeeded(episode, place(episode, "dragged_1", target(episode, 0)))


def test_rearrange_distractor_put_on_the_target_fails_only_once_the_goals_are_met() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 1 and not conflicting(s)), L1)
    with task.build(spec) as episode:
        goal = target(episode, 0)
        assert_running(place(episode, "distractor", goal), "0 of 1 goals achieved")
        result = place(episode, "dragged_1", goal)
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged_1'")


def test_rearrange_object_placed_within_reach_of_the_distractor_fails_at_the_end() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 1 and not conflicting(s)), L1)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        goal = target(episode, 0)
        near = offset(episode, goal, eps + 0.03, "distractor")  # the distractor off the target itself
        assert_running(place(episode, "distractor", near), "0 of 1 goals achieved")
        ux, uy = (near.x - goal.x) / (eps + 0.03), (near.y - goal.y) / (eps + 0.03)
        result = place(episode, "dragged_1", Point(goal.x + 0.05 * ux, goal.y + 0.05 * uy))
        d = episode.poses()["distractor"]
        assert distance(episode, "distractor", goal) >= eps and distance(episode, "dragged_1", goal) < eps
        assert distance(episode, "dragged_1", Point(d.x, d.y)) < eps
        assert_failed(episode, result, "'dragged_1' was put onto distractor 'distractor'")


def test_rearrange_pending_object_leaving_the_workspace_fails_but_a_placed_one_does_not() -> None:
    task = get_task("rearrange")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    with task.build(spec) as episode:
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 2 goals achieved")
        teleport(episode, "dragged_1", 0.22, episode.poses()["dragged_1"].y)
        assert_running(episode.step(action := miss(episode)), missed("1 of 2 goals achieved", action))
        teleport(episode, "dragged_2", 0.22, episode.poses()["dragged_2"].y)
        result = episode.step(action := miss(episode))
        assert_failed(episode, result, missed("'dragged_2' left the workspace", action))


# -- rearrange_then_restore ----------------------------------------------------------------------------------
def test_restore_before_rearranging_is_not_success() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    with task.build(spec) as episode:
        start = episode.poses()["dragged_1"]
        result = place(episode, "dragged_1", Point(start.x, start.y))
        assert result.executed and distance(episode, "dragged_1", Point(start.x, start.y)) < 0.01
        assert_running(result, "0 of 4 goals achieved")  # the restore goals are not tested before phase 2


def test_rearranged_but_never_restored_runs_out_of_steps() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    with task.build(spec) as episode:
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 4 goals achieved")
        assert_running(place(episode, "dragged_2", target(episode, 1)), "2 of 4 goals achieved")
        action = miss(episode)
        results = [episode.step(action) for _ in range(spec.step_budget - 2)]
        for r in results[:-1]:
            assert_running(r, missed("2 of 4 goals achieved", action))
        assert_failed(episode, results[-1], missed(f"step budget of {spec.step_budget} used up", action))


def test_restoring_only_some_objects_is_not_success() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    with task.build(spec) as episode:
        starts = episode.poses()
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 4 goals achieved")
        assert_running(place(episode, "dragged_2", target(episode, 1)), "2 of 4 goals achieved")
        s1, s2 = starts["dragged_1"], starts["dragged_2"]
        assert_running(place(episode, "dragged_1", Point(s1.x, s1.y)), "3 of 4 goals achieved")
        assert_succeeded(episode, place(episode, "dragged_2", Point(s2.x, s2.y)))


def test_restore_just_outside_the_tolerance_is_not_restored() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 1 and not conflicting(s)), L1)
    restore = next(i for i, g in enumerate(spec.goals) if g.phase == 1)
    eps = spec.goals[restore].eps
    with task.build(spec) as episode:
        start = target(episode, restore)
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 2 goals achieved")
        result = place(episode, "dragged_1", offset(episode, start, eps + MARGIN, "dragged_1"))
        assert eps < distance(episode, "dragged_1", start) < eps + 2 * MARGIN
        assert_running(result, "1 of 2 goals achieved")
        result = place(episode, "dragged_1", offset(episode, start, eps - MARGIN, "dragged_1"))
        assert_succeeded(episode, result)


def test_restore_with_the_conflicting_distractor_left_near_its_target_fails_at_the_end() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, conflicting), L1)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        goal, start = target(episode, 0), episode.poses()["dragged_1"]
        # the distractor nudged aside but still within the target's tolerance when the last goal is met
        side = offset(episode, goal, 0.06, "distractor")
        assert_running(place(episode, "distractor", side), "0 of 2 goals achieved")
        other = Point(2 * goal.x - side.x, 2 * goal.y - side.y)
        assert_running(place(episode, "dragged_1", other), "1 of 2 goals achieved")
        result = place(episode, "dragged_1", Point(start.x, start.y))
        assert distance(episode, "distractor", goal) < eps
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged_1'")


def test_restore_with_the_conflicting_distractor_put_back_where_it_started_fails() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, conflicting), L1)
    with task.build(spec) as episode:
        home = {k: Point(p.x, p.y) for k, p in episode.poses().items()}
        assert_running(place(episode, "distractor", free_point(episode, "distractor")),
                       "0 of 2 goals achieved")
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 2 goals achieved")
        assert_running(place(episode, "dragged_1", free_point(episode, "dragged_1")),
                       "1 of 2 goals achieved")  # off the target again: the rearrange goal stays achieved
        assert_running(place(episode, "distractor", home["distractor"]), "1 of 2 goals achieved")
        result = place(episode, "dragged_1", home["dragged_1"])
        # spec 9.11: the original setup restored in full, yet the distractor sits on a rearrange target
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged_1'")


def test_restore_with_the_distractor_at_a_start_pose_fails_at_the_end() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 1 and not conflicting(s)), L1)
    eps = spec.goals[0].eps
    with task.build(spec) as episode:
        start = episode.poses()["dragged_1"]
        home = Point(start.x, start.y)
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 2 goals achieved")
        side = offset(episode, home, 0.06, "distractor")
        assert_running(place(episode, "distractor", side), "1 of 2 goals achieved")
        result = place(episode, "dragged_1", Point(2 * home.x - side.x, 2 * home.y - side.y))
        assert distance(episode, "dragged_1", home) < eps and distance(episode, "distractor", home) < eps
        assert_failed(episode, result, "distractor 'distractor' is at the target of 'dragged_1'")


def test_rearranged_object_leaving_the_workspace_before_its_restore_fails() -> None:
    task = get_task("rearrange_then_restore")
    spec = task.sample(first_seed(task, lambda s: dragged_count(s) == 2), L1)
    with task.build(spec) as episode:
        assert_running(place(episode, "dragged_1", target(episode, 0)), "1 of 4 goals achieved")
        teleport(episode, "dragged_1", 0.22, episode.poses()["dragged_1"].y)
        result = episode.step(action := miss(episode))
        assert_failed(episode, result, missed("'dragged_1' left the workspace", action))
