"""Failing verdicts of follow_motion, follow_order, manipulate_old_neighbor and pick_in_order_then_restore."""

from __future__ import annotations

from nlap_local.env.actions import Action, PlanarPose, StepResult
from nlap_local.tasks import get_task
from nlap_local.tasks.episode import Episode
from nlap_local.tasks.goals import Point, in_workspace

from .verdicts import distance, near, over_the_edge

NO_PROGRESS = "the step did not complete the next move"


def target(episode: Episode, goal: int) -> Point:
    """The resolved (only) target of goal `goal`."""
    return episode.state.tracker.points[goal][0]


def miss() -> Action:
    """A pick at an empty corner of the table (follow_motion has nothing near (0.26, -0.49))."""
    return Action(PlanarPose(0.26, -0.49), PlanarPose(0.5, 0.0))


# -- follow_motion (L4) ------------------------------------------------------------------------------------


def test_follow_motion_fails_when_the_object_skips_straight_to_the_last_way_point() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    path = spec.param("path")
    assert isinstance(path, tuple) and path[2] != path[0]  # seed 0 goes on round the circle, so the skip is real
    with task.build(spec) as episode:
        result = episode.step(episode.move_to("dragged", target(episode, 1)))
        assert distance(episode, "dragged", target(episode, 1)) < 0.01
        assert result == StepResult(False, True, NO_PROGRESS, 1)
        assert result.done
        assert episode.step(episode.move_to("dragged", target(episode, 0))) == result  # done: a no-op


def test_follow_motion_fails_on_a_place_just_outside_the_tolerance() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    with task.build(spec) as episode:
        goal = target(episode, 0)
        result = episode.step(episode.move_to("dragged", near(episode, goal, 0.11, {"dragged"})))
        assert 0.1 < distance(episode, "dragged", goal) < 0.12
        assert result == StepResult(False, True, NO_PROGRESS, 1)


def test_follow_motion_counts_a_place_just_inside_the_tolerance_and_then_succeeds() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    with task.build(spec) as episode:
        goal = target(episode, 0)
        first = episode.step(episode.move_to("dragged", near(episode, goal, 0.09, {"dragged"})))
        assert 0.08 < distance(episode, "dragged", goal) < 0.1
        assert first == StepResult(False, False, "1 of 2 goals achieved", 1)
        assert not first.done
        second = episode.step(episode.move_to("dragged", target(episode, 1)))
        assert second == StepResult(True, False, "all goals achieved", 2)


def test_follow_motion_fails_when_the_second_step_goes_back_instead_of_on() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    with task.build(spec) as episode:
        start = episode.poses()["dragged"]
        assert episode.step(episode.move_to("dragged", target(episode, 0))) == \
            StepResult(False, False, "1 of 2 goals achieved", 1)
        result = episode.step(episode.move_to("dragged", Point(start.x, start.y)))
        assert result == StepResult(False, True, NO_PROGRESS, 2)


def test_follow_motion_fails_on_a_pick_that_moves_nothing() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    with task.build(spec) as episode:
        result = episode.step(miss())
        assert result == StepResult(False, True, f"{NO_PROGRESS} (nothing to pick at (0.260, -0.490))", 1, False)


def test_follow_motion_fails_when_only_the_centre_distractor_is_moved() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    with task.build(spec) as episode:
        centre = episode.poses()["distractor"]
        result = episode.step(episode.move_to("distractor", Point(centre.x - 0.05, centre.y)))
        assert result == StepResult(False, True, NO_PROGRESS, 1)


def test_follow_motion_fails_when_the_object_leaves_the_workspace() -> None:
    task = get_task("follow_motion")
    spec = task.sample(0, "L4")
    with task.build(spec) as episode:
        result = episode.step(over_the_edge(episode, "dragged"))
        assert not in_workspace(episode.poses()["dragged"])
        assert result == StepResult(False, True, "'dragged' left the workspace", 1)


# -- follow_order (L1) -------------------------------------------------------------------------------------


def test_follow_order_fails_when_the_second_move_is_made_first() -> None:
    task = get_task("follow_order")
    spec = task.sample(2, "L1")
    # seed 2: object_1 onto stack 2, then object_3 onto stack 2; the second move can be made first
    assert spec.param("moves") == ((0, 1), (2, 1))
    assert [g.obj for g in spec.goals] == ["object_1", "object_3"]
    with task.build(spec) as episode:
        result = episode.step(episode.move_to("object_3", target(episode, 1)))
        assert distance(episode, "object_3", target(episode, 1)) < 0.1
        assert result == StepResult(False, True, NO_PROGRESS, 1)


def test_follow_order_fails_when_the_second_step_stacks_the_wrong_object() -> None:
    task = get_task("follow_order")
    spec = task.sample(2, "L1")
    with task.build(spec) as episode:
        assert episode.step(episode.move_to("object_1", target(episode, 0))) == \
            StepResult(False, False, "1 of 2 goals achieved", 1)
        # the next move is object_3 onto stack 2; onto the now empty stack 1 instead
        empty = spec.object_spec("object_1").pose
        result = episode.step(episode.move_to("object_3", Point(empty.x, empty.y)))
        assert distance(episode, "object_3", Point(empty.x, empty.y)) < 0.01
        assert result == StepResult(False, True, NO_PROGRESS, 2)


def test_follow_order_fails_on_a_place_just_outside_the_tolerance() -> None:
    task = get_task("follow_order")
    spec = task.sample(2, "L1")
    with task.build(spec) as episode:
        goal = target(episode, 0)
        result = episode.step(episode.move_to("object_1", near(episode, goal, 0.11, {"object_1", "object_2"})))
        assert 0.1 < distance(episode, "object_1", goal) < 0.12
        assert result == StepResult(False, True, NO_PROGRESS, 1)


def test_follow_order_counts_a_place_just_inside_the_tolerance_and_then_succeeds() -> None:
    task = get_task("follow_order")
    spec = task.sample(2, "L1")
    with task.build(spec) as episode:
        goal = target(episode, 0)
        first = episode.step(episode.move_to("object_1", near(episode, goal, 0.09, {"object_1", "object_2"})))
        assert 0.08 < distance(episode, "object_1", goal) < 0.1
        assert first == StepResult(False, False, "1 of 2 goals achieved", 1)
        second = episode.step(episode.move_to("object_3", target(episode, 1)))
        assert second == StepResult(True, False, "all goals achieved", 2)


def test_follow_order_fails_when_a_stacked_object_leaves_the_workspace() -> None:
    task = get_task("follow_order")
    spec = task.sample(2, "L1")
    with task.build(spec) as episode:
        result = episode.step(over_the_edge(episode, "object_1"))
        assert not in_workspace(episode.poses()["object_1"])
        assert result == StepResult(False, True, "'object_1' left the workspace", 1)


# -- manipulate_old_neighbor (L1) --------------------------------------------------------------------------

# seed 1 has a square base: an object put 9 or 11 cm from its centre stays there (a container's wall would
# shift it across the tolerance)


def test_manipulate_old_neighbor_fails_when_the_neighbour_reaches_the_base_first() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        result = episode.step(episode.move_to("neighbor", target(episode, 1)))
        assert distance(episode, "neighbor", target(episode, 1)) < 0.1
        assert result == StepResult(False, True, "the neighbour reached the base before the target", 1)
        assert result.done


def test_manipulate_old_neighbor_fails_when_the_target_is_put_onto_a_distractor() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        onto = episode.poses()["distractor_2"]
        result = episode.step(episode.move_to("dragged", Point(onto.x, onto.y)))
        assert result == StepResult(False, True, "'dragged' was put onto distractor 'distractor_2'", 1)


def test_manipulate_old_neighbor_fails_when_a_distractor_is_put_into_the_base() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        result = episode.step(episode.move_to("distractor_3", target(episode, 0)))
        assert result == StepResult(False, True, "distractor 'distractor_3' is at the target of 'dragged'", 1)


def test_manipulate_old_neighbor_does_not_count_a_place_just_outside_the_tolerance() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        base = target(episode, 0)
        result = episode.step(episode.move_to("dragged", near(episode, base, 0.11, {"dragged", "base"})))
        assert 0.1 < distance(episode, "dragged", base) < 0.12
        assert result == StepResult(False, False, "0 of 2 goals achieved", 1)


def test_manipulate_old_neighbor_counts_a_place_just_inside_the_tolerance_then_needs_the_neighbour() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        base = target(episode, 0)
        first = episode.step(episode.move_to("dragged", near(episode, base, 0.09, {"dragged", "base"})))
        assert 0.08 < distance(episode, "dragged", base) < 0.1
        assert first == StepResult(False, False, "1 of 2 goals achieved", 1)
        second = episode.step(episode.move_to("neighbor", base))
        assert second == StepResult(True, False, "all goals achieved", 2)


def test_manipulate_old_neighbor_fails_when_the_target_leaves_the_workspace() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        result = episode.step(over_the_edge(episode, "dragged"))
        assert not in_workspace(episode.poses()["dragged"])
        assert result == StepResult(False, True, "'dragged' left the workspace", 1)


def test_manipulate_old_neighbor_fails_when_the_neighbour_leaves_the_workspace_after_the_target_is_in() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        assert episode.step(episode.move_to("dragged", target(episode, 0))) == \
            StepResult(False, False, "1 of 2 goals achieved", 1)
        result = episode.step(over_the_edge(episode, "neighbor"))
        assert not in_workspace(episode.poses()["neighbor"])
        assert result == StepResult(False, True, "'neighbor' left the workspace", 2)


def test_manipulate_old_neighbor_fails_at_the_step_budget_with_only_the_target_in() -> None:
    task = get_task("manipulate_old_neighbor")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        results = [episode.step(episode.move_to("dragged", target(episode, 0)))]
        spot = episode.poses()["distractor_1"]
        while not episode.result.done:  # put a distractor back where it is: a real step, no progress
            results.append(episode.step(episode.move_to("distractor_1", Point(spot.x, spot.y))))
        assert [r.reason for r in results[:-1]] == ["1 of 2 goals achieved"] * (spec.step_budget - 1)
        assert not any(r.done for r in results[:-1])
        assert results[-1] == StepResult(False, True, f"step budget of {spec.step_budget} used up", spec.step_budget)


# -- pick_in_order_then_restore (L1) -----------------------------------------------------------------------

# seed 1 has frame bases: hollow, so the object rests on the table where it is put


def test_pick_in_order_then_restore_fails_when_the_second_base_is_reached_first() -> None:
    task = get_task("pick_in_order_then_restore")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        result = episode.step(episode.move_to("dragged", target(episode, 1)))
        assert distance(episode, "dragged", target(episode, 1)) < 0.05
        assert result == StepResult(False, True, "a later base was reached before the current one", 1)


def test_pick_in_order_then_restore_does_not_fail_on_a_return_to_the_original_base_too_early() -> None:
    task = get_task("pick_in_order_then_restore")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        assert episode.step(episode.move_to("dragged", target(episode, 0))) == \
            StepResult(False, False, "1 of 3 goals achieved", 1)
        # back home before the second base: not a skip (spec 5.17), and not the restore either
        early = episode.step(episode.move_to("dragged", target(episode, 2)))
        assert distance(episode, "dragged", target(episode, 2)) < 0.05
        assert early == StepResult(False, False, "1 of 3 goals achieved", 2)
        assert episode.step(episode.move_to("dragged", target(episode, 1))) == \
            StepResult(False, False, "2 of 3 goals achieved", 3)
        assert episode.step(episode.move_to("dragged", target(episode, 2))) == \
            StepResult(True, False, "all goals achieved", 4)


def test_pick_in_order_then_restore_does_not_count_a_place_just_outside_the_tolerance() -> None:
    task = get_task("pick_in_order_then_restore")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        first = target(episode, 0)
        result = episode.step(episode.move_to("dragged", near(episode, first, 0.055, {"dragged", "target_base_1"})))
        assert 0.05 < distance(episode, "dragged", first) < 0.06
        assert result == StepResult(False, False, "0 of 3 goals achieved", 1)


def test_pick_in_order_then_restore_counts_a_place_just_inside_the_tolerance() -> None:
    task = get_task("pick_in_order_then_restore")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        first = target(episode, 0)
        result = episode.step(episode.move_to("dragged", near(episode, first, 0.045, {"dragged", "target_base_1"})))
        assert 0.04 < distance(episode, "dragged", first) < 0.05
        assert result == StepResult(False, False, "1 of 3 goals achieved", 1)


def test_pick_in_order_then_restore_fails_when_the_object_leaves_the_workspace() -> None:
    task = get_task("pick_in_order_then_restore")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        result = episode.step(over_the_edge(episode, "dragged"))
        assert not in_workspace(episode.poses()["dragged"])
        assert result == StepResult(False, True, "'dragged' left the workspace", 1)


def test_pick_in_order_then_restore_fails_at_the_step_budget_when_it_stops_after_one_base() -> None:
    task = get_task("pick_in_order_then_restore")
    spec = task.sample(1, "L1")
    with task.build(spec) as episode:
        results = []
        while not episode.result.done:  # keep re-placing it in the first base: real steps, no progress
            results.append(episode.step(episode.move_to("dragged", target(episode, 0))))
        assert [r.reason for r in results[:-1]] == ["1 of 3 goals achieved"] * (spec.step_budget - 1)
        assert results[-1] == StepResult(False, True, f"step budget of {spec.step_budget} used up", spec.step_budget)
