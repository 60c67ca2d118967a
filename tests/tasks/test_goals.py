"""Success machinery on plain poses: tolerances, phases, the two-sided distractor rule, sweep zones."""

from __future__ import annotations

import math

import numpy as np

from nlap_local.tasks.goals import (
    GoalTracker,
    Point,
    distractor_violation,
    left_workspace,
    pose_matches,
    yaw_error,
)
from nlap_local.tasks.placement import Occupancy, hollow_conflict, sample_pose
from nlap_local.tasks.spec import Goal, ObjectSpec, TablePose, Target, Zone
from nlap_local.tasks.sweeping import all_inside, any_inside, segment_hits_box


def test_position_tolerance_is_strict() -> None:
    assert pose_matches(TablePose(0.5, 0.0), Point(0.5, 0.0999), 0.1, None, None)
    assert not pose_matches(TablePose(0.5, 0.0), Point(0.5, 0.1), 0.1, None, None)


def test_yaw_is_compared_modulo_the_symmetry() -> None:
    assert math.isclose(yaw_error(0.1, 2 * math.pi - 0.1, 2 * math.pi), 0.2)
    assert yaw_error(1.0, 3.0, 0.0) == 0.0  # symmetry 0: no rotation check
    rot = math.radians(15)
    assert pose_matches(TablePose(0.5, 0, 0, 1.0), Point(0.5, 0, 1.0 + math.radians(14)), 0.1, rot, 2 * math.pi)
    assert not pose_matches(TablePose(0.5, 0, 0, 1.0), Point(0.5, 0, 1.0 + math.radians(16)), 0.1, rot, 2 * math.pi)


def test_phases_and_goals_staying_achieved() -> None:
    initial = {"a": TablePose(0.3, 0.0), "b": TablePose(0.6, 0.2)}
    goals = [Goal("a", (Target(0.6, 0.0),), phase=0), Goal("a", (Target(of="a"),), phase=1)]
    tracker = GoalTracker(goals, initial)
    assert tracker.update(initial) == []  # phase 1 (back to the start) is not tested yet
    moved = {"a": TablePose(0.62, 0.0), "b": initial["b"]}
    assert tracker.update(moved) == [0] and tracker.phase() == 1
    assert tracker.update(initial) == [1] and tracker.done
    assert left_workspace({"a"}, {"a": TablePose(0.8, 0.0)}) is not None


def test_distractor_rule_is_two_sided() -> None:
    initial = {"obj": TablePose(0.3, 0.3), "base": TablePose(0.6, 0.0), "d": TablePose(0.3, -0.3)}
    tracker = GoalTracker([Goal("obj", (Target(of="base"),))], initial)
    assert distractor_violation(tracker, ["d"], initial) is None
    assert distractor_violation(tracker, ["d"], {**initial, "d": TablePose(0.62, 0.0)}) is not None  # into the target
    assert distractor_violation(tracker, ["d"], {**initial, "obj": TablePose(0.3, -0.25)}) is not None  # onto d


def test_sweep_zone_needs_every_sample_point() -> None:
    zone = Zone(0.4, 0.5, -0.1, 0.1)
    assert all_inside(TablePose(0.45, 0.0, 0, 0.7), zone)
    assert not all_inside(TablePose(0.405, 0.0), zone) and any_inside(TablePose(0.405, 0.0), zone)
    line = Zone(0.34, 0.38, -0.17, 0.17)
    assert segment_hits_box(np.array([0.45, 0.0]), np.array([0.30, 0.0]), line, 0.02)  # the oracle's route check
    assert not segment_hits_box(np.array([0.6, 0.0]), np.array([0.45, 0.0]), line, 0.02)
    assert not segment_hits_box(np.array([0.45, 0.2]), np.array([0.30, 0.2]), line, 0.02)


def test_placement_sampler_keeps_objects_apart() -> None:
    rng = np.random.default_rng(0)
    grid = Occupancy()
    placed: list[ObjectSpec] = []
    for i in range(4):
        pose = sample_pose(rng, grid, (0.144, 0.144, 0.036))
        obj = ObjectSpec(f"o{i}", "letter A", "red", pose, (0.144, 0.144, 0.036))
        assert all(math.hypot(pose.x - o.pose.x, pose.y - o.pose.y) > 0.1 for o in placed)
        assert 0.25 + 0.09 < pose.x < 0.75 - 0.09 and -0.5 + 0.09 < pose.y < 0.5 - 0.09
        placed.append(obj)
        grid.add(obj)
    frame = ObjectSpec("f", "frame", "blue", TablePose(0.5, 0.0), (0.225, 0.225, 0.0), True)
    assert hollow_conflict((TablePose(0.55, 0.05), (0.144, 0.144, 0.036)), frame)
    assert not hollow_conflict((TablePose(0.5, 0.3), (0.144, 0.144, 0.036)), frame)


def test_generator_rejects_layouts_that_start_inside_the_distractor_rule() -> None:
    import dataclasses

    import pytest

    from nlap_local.tasks import get_task
    from nlap_local.tasks.placement import SamplingError

    task = get_task("same_texture")
    spec = task.sample(0, "L4")
    task.check_solvable(spec)
    target = spec.object_spec("target_1")
    moved = dataclasses.replace(spec.object_spec("distractor"), pose=TablePose(target.pose.x + 0.05, target.pose.y))
    bad = dataclasses.replace(spec, objects=tuple(moved if o.key == "distractor" else o for o in spec.objects))
    with pytest.raises(SamplingError):
        task.check_solvable(bad)
