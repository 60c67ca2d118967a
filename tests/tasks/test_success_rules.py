"""The success rules on plain poses at their exact boundaries: each verdict and reason, no simulator."""

from __future__ import annotations

import dataclasses
import math

import pytest

from nlap_local.env.actions import StepResult
from nlap_local.tasks import get_task
from nlap_local.tasks.episode import EpisodeState
from nlap_local.tasks.goals import (
    GoalTracker,
    Point,
    distractor_violation,
    in_workspace,
    left_workspace,
    pose_matches,
    resolve,
    yaw_error,
)
from nlap_local.tasks.placement import SamplingError
from nlap_local.tasks.spec import EpisodeSpec, Goal, TablePose, Target, Zone

# Binary fractions, so a distance computed from them is exact and a boundary is met exactly.
EIGHTH = 0.125


def test_the_workspace_box_includes_its_edges_and_nothing_past_them() -> None:
    for x, y in [(0.25, 0.0), (0.75, 0.0), (0.5, -0.5), (0.5, 0.5), (0.25, -0.5), (0.75, 0.5)]:
        assert in_workspace(TablePose(x, y)), (x, y)
    for x, y in [(0.2499, 0.0), (0.7501, 0.0), (0.5, -0.5001), (0.5, 0.5001)]:
        assert not in_workspace(TablePose(x, y)), (x, y)


def test_left_workspace_names_the_first_key_in_order() -> None:
    poses = {"b": TablePose(0.9, 0.0), "a": TablePose(0.1, 0.0), "c": TablePose(0.5, 0.0)}
    assert left_workspace({"c", "b", "a"}, poses) == "'a' left the workspace"
    assert left_workspace(["b", "c"], poses) == "'b' left the workspace"
    assert left_workspace({"c"}, poses) is None


def test_resolve_adds_offsets_to_the_settled_pose_and_keeps_a_fixed_point() -> None:
    initial = {"base": TablePose(0.5, -0.25, 0.1, 1.0)}
    assert resolve(Target(0.5, 0.25, 0.75), initial) == Point(0.5, 0.25, 0.75)
    assert resolve(Target(0.125, -0.25, 0.5, of="base"), initial) == Point(0.625, -0.5, 1.5)
    assert resolve(Target(0.0, 0.0, None, of="base"), initial) == Point(0.5, -0.25, None)


def test_yaw_error_folds_into_half_the_symmetry() -> None:
    quarter = math.pi / 2
    assert yaw_error(0.0, 0.25, None) == 0.0
    assert yaw_error(1.0, 0.25, quarter) == pytest.approx(0.75 - 0.0)
    assert yaw_error(0.25, 1.5, quarter) == pytest.approx(quarter - 1.25)
    assert yaw_error(-0.25, 0.0, 2 * math.pi) == pytest.approx(0.25)


def test_the_position_tolerance_is_strict_at_exactly_eps() -> None:
    assert not pose_matches(TablePose(0.5, 0.0), Point(0.5, EIGHTH), EIGHTH, None, None)
    assert pose_matches(TablePose(0.5, 0.0), Point(0.5, EIGHTH), EIGHTH + 1e-9, None, None)


def test_the_rotation_tolerance_is_strict_and_skipped_without_a_target_yaw() -> None:
    full = 2 * math.pi
    assert not pose_matches(TablePose(0.5, 0.0, 0.0, 0.5), Point(0.5, 0.0, 0.25), 0.1, 0.25, full)
    assert pose_matches(TablePose(0.5, 0.0, 0.0, 0.5), Point(0.5, 0.0, 0.25), 0.1, 0.2500001, full)
    assert pose_matches(TablePose(0.5, 0.0, 0.0, 3.0), Point(0.5, 0.0, None), 0.1, 0.25, full)
    assert pose_matches(TablePose(0.5, 0.0, 0.0, 3.0), Point(0.5, 0.0, 0.0), 0.1, None, full)


def _tracker(*goals: Goal) -> GoalTracker:
    return GoalTracker(goals, {})


def test_a_goal_matches_any_of_its_targets_with_its_own_tolerances() -> None:
    tracker = _tracker(Goal("a", (Target(0.5, 0.0), Target(0.5, 0.25)), eps=EIGHTH),
                       Goal("a", (Target(0.5, 0.0, 1.0),), eps=0.5, rot_eps=0.25, symmetry=2 * math.pi))
    assert tracker.matches(0, TablePose(0.5, 0.25 + 0.1)) and not tracker.matches(0, TablePose(0.5, EIGHTH))
    assert tracker.matches(1, TablePose(0.75, 0.0, 0.0, 1.2)) and not tracker.matches(1, TablePose(0.5, 0.0, 0.0, 1.3))


def test_phases_are_worked_in_order_and_oracle_only_goals_never_count() -> None:
    tracker = _tracker(Goal("a", (Target(0.5, 0.0),), phase=1), Goal("b", (Target(0.5, 0.0),), phase=0),
                       Goal("c", (Target(0.5, 0.0),), phase=0, oracle_only=True),
                       Goal("d", (Target(0.5, 0.0),), phase=1))
    assert tracker.phase() == 0
    assert tracker.current() == [1]
    assert tracker.current(oracle=True) == [2]
    assert tracker.pending_objects() == {"a", "b", "d"}
    far = TablePose(0.3, 0.4)
    at = TablePose(0.5, 0.0)
    assert tracker.update({"a": at, "b": far, "c": at, "d": at}) == [2]  # phase 1 is not tested yet
    assert tracker.current(oracle=True) == [1] and not tracker.done
    assert tracker.update({"a": at, "b": at, "c": at, "d": far}) == [1]
    assert tracker.phase() == 1 and tracker.current() == [0, 3] and tracker.pending_objects() == {"a", "d"}
    assert tracker.update({"a": far, "b": far, "c": far, "d": at}, test=[3]) == [3]
    assert tracker.achieved == [False, True, True, True] and tracker.current() == [0]
    assert tracker.update({"a": at, "b": far, "c": far, "d": far}) == [0]
    assert tracker.done and tracker.phase() is None and tracker.current() == [] and tracker.pending_objects() == set()


def test_update_tests_exactly_the_goals_asked_for() -> None:
    tracker = _tracker(Goal("a", (Target(0.5, 0.0),), phase=1), Goal("b", (Target(0.5, 0.0),), phase=0))
    at = TablePose(0.5, 0.0)
    assert tracker.update({"a": at, "b": at}, test=[0]) == [0]  # out of phase, but asked for
    assert tracker.achieved == [True, False]
    assert tracker.update({"a": at, "b": at}, test=[]) == []


def test_zone_goals_are_left_to_their_task() -> None:
    tracker = _tracker(Goal("a", zone=Zone(0.4, 0.6, -0.1, 0.1)), Goal("b", (Target(0.5, 0.0),)))
    assert tracker.update({"a": TablePose(0.5, 0.0), "b": TablePose(0.5, 0.0)}) == [1]
    assert tracker.achieved == [False, True]


def test_the_distractor_rule_at_its_tolerance_and_margin() -> None:
    tracker = _tracker(Goal("obj", (Target(0.5, 0.0),), eps=EIGHTH))
    base = {"obj": TablePose(0.3, -0.4), "d": TablePose(0.5, EIGHTH)}
    assert distractor_violation(tracker, ["d"], base) is None  # exactly eps from the target: outside
    assert distractor_violation(tracker, ["d"], base, margin=0.0625) == "distractor 'd' is at the target of 'obj'"
    assert distractor_violation(tracker, ["d"], {**base, "d": TablePose(0.5, 0.1)}) == (
        "distractor 'd' is at the target of 'obj'")
    # the other side: the goal object put within eps (plus the margin) of the distractor
    onto = {"obj": TablePose(0.3, 0.0), "d": TablePose(0.3, 0.1875)}
    assert distractor_violation(tracker, ["d"], onto) is None
    assert distractor_violation(tracker, ["d"], onto, margin=0.0625 + 1e-9) == "'obj' was put onto distractor 'd'"


def test_the_distractor_rule_skips_oracle_only_and_zone_goals_but_not_the_goals_after_them() -> None:
    tracker = _tracker(Goal("o", (Target(0.5, 0.0),), oracle_only=True), Goal("z", zone=Zone(0.4, 0.6, -0.1, 0.1)),
                       Goal("obj", (Target(0.6, 0.25),)))
    poses = {"o": TablePose(0.3, 0.3), "z": TablePose(0.3, -0.3), "obj": TablePose(0.7, -0.4),
             "d": TablePose(0.5, 0.0)}
    assert distractor_violation(tracker, ["d"], poses) is None  # at the oracle-only target, in the zone
    assert distractor_violation(tracker, ["d"], {**poses, "d": TablePose(0.6, 0.25)}) == (
        "distractor 'd' is at the target of 'obj'")


def test_the_distractor_rule_compares_yaw_only_when_asked() -> None:
    tracker = _tracker(Goal("obj", (Target(0.5, 0.0),), rot_eps=0.25, symmetry=2 * math.pi))
    poses = {"obj": TablePose(0.3, 0.0, 0.0, 0.0), "d": TablePose(0.3, 0.0, 0.0, 1.0)}
    assert distractor_violation(tracker, ["d"], poses) == "'obj' was put onto distractor 'd'"
    assert distractor_violation(tracker, ["d"], poses, with_yaw=True) is None
    turned = {**poses, "obj": TablePose(0.3, 0.0, 0.0, 0.875)}
    assert distractor_violation(tracker, ["d"], turned, with_yaw=True) == "'obj' was put onto distractor 'd'"


def test_a_distractor_that_is_the_goal_object_is_not_put_onto_itself() -> None:
    tracker = _tracker(Goal("obj", (Target(0.5, 0.0),)))
    assert distractor_violation(tracker, ["obj"], {"obj": TablePose(0.3, 0.0)}) is None


# -- Task.evaluate and the tasks that add to it, on hand-made specs and poses

def _spec(goals: tuple[Goal, ...], distractors: tuple[str, ...] = (), **params: object) -> EpisodeSpec:
    from nlap_local.tasks.spec import Prompt

    return EpisodeSpec("rules", "L1", 0, "pick_and_place", 5, (), Prompt("", "", ()), goals, distractors,
                       tuple(sorted(params.items())))


def _state(spec: EpisodeSpec, step: int = 1, initial: dict[str, TablePose] | None = None) -> EpisodeState:
    return EpisodeState(spec, GoalTracker(spec.goals, initial or {}), step=step)


def _judge(task, state: EpisodeState, poses: dict[str, TablePose]) -> StepResult:
    """What Episode._judge does after a step: update the goals, then ask the task."""
    return task.evaluate(state, poses, state.tracker.update(poses))


def _rules(**attrs: object):
    from nlap_local.tasks.base import Task

    return type("Rules", (Task,), {"id": "rules", "oracle_max_steps": 3, **attrs})()


AT, FAR, OUT = TablePose(0.5, 0.0), TablePose(0.3, 0.4), TablePose(0.8, 0.0)
TWO = (Goal("a", (Target(0.5, 0.0),)), Goal("b", (Target(0.5, 0.0),)),
       Goal("c", (Target(0.5, 0.0),), oracle_only=True))


def test_default_rules_count_agent_goals_and_succeed_when_all_are_met() -> None:
    task, state = _rules(), _state(_spec(TWO))
    assert _judge(task, state, {"a": AT, "b": FAR, "c": AT}) == StepResult(False, False, "1 of 2 goals achieved", 1)
    state.step = 2
    assert _judge(task, state, {"a": FAR, "b": AT, "c": FAR}) == StepResult(True, False, "all goals achieved", 2)


def test_a_pending_goal_object_out_of_the_workspace_fails_but_a_finished_one_may_leave() -> None:
    task, state = _rules(), _state(_spec(TWO))
    assert _judge(task, state, {"a": AT, "b": FAR, "c": FAR}).success is False
    assert _judge(task, state, {"a": OUT, "b": FAR, "c": OUT}) == StepResult(False, False, "1 of 2 goals achieved", 1)
    assert _judge(task, state, {"a": OUT, "b": OUT, "c": FAR}) == StepResult(False, True, "'b' left the workspace", 1)


def test_must_progress_fails_a_step_that_completes_no_agent_goal() -> None:
    task = _rules(must_progress=True, distractor_check="none")
    phased = (Goal("a", (Target(0.5, 0.0),), phase=0), Goal("a", (Target(0.5, 0.25),), phase=1),
              Goal("a", (Target(0.5, -0.25),), oracle_only=True))
    state = _state(_spec(phased), step=0)
    assert _judge(task, state, {"a": FAR}) == StepResult(False, False, "0 of 2 goals achieved", 0)  # at the build
    state.step = 1
    assert _judge(task, state, {"a": AT}) == StepResult(False, False, "1 of 2 goals achieved", 1)
    state.step = 2
    assert _judge(task, state, {"a": TablePose(0.5, -0.25)}) == StepResult(
        False, True, "the step did not complete the next move", 2)  # only the oracle's goal: no progress
    state = _state(_spec(phased), step=3)
    state.tracker.achieved = [True, False, False]
    assert _judge(task, state, {"a": TablePose(0.5, 0.25)}) == StepResult(True, False, "all goals achieved", 3)


def test_the_every_step_distractor_rule_fails_at_once() -> None:
    task, state = _rules(), _state(_spec(TWO, ("d",)))
    poses = {"a": FAR, "b": FAR, "c": FAR, "d": AT}
    assert _judge(task, state, poses) == StepResult(False, True, "distractor 'd' is at the target of 'a'", 1)


def test_the_at_end_distractor_rule_waits_for_every_goal() -> None:
    task = _rules(distractor_check="at_end")
    state = _state(_spec(TWO[:1], ("d",)))
    assert _judge(task, state, {"a": FAR, "d": AT}) == StepResult(False, False, "0 of 1 goals achieved", 1)
    assert _judge(task, state, {"a": AT, "d": TablePose(0.5, 0.05)}) == StepResult(
        False, True, "distractor 'd' is at the target of 'a'", 1)
    state = _state(_spec(TWO[:1], ("d",)))
    assert _judge(task, state, {"a": AT, "d": FAR}) == StepResult(True, False, "all goals achieved", 1)
    assert _judge(_rules(distractor_check="none"), _state(_spec(TWO[:1], ("d",))),
                  {"a": AT, "d": AT}) == StepResult(True, False, "all goals achieved", 1)


def test_distractor_yaw_is_passed_to_the_rule() -> None:
    goal = (Goal("a", (Target(0.5, 0.0),), rot_eps=0.25, symmetry=2 * math.pi),)
    poses = {"a": TablePose(0.3, 0.0, 0.0, 0.0), "d": TablePose(0.3, 0.0, 0.0, 1.0)}
    assert _judge(_rules(distractor_yaw=True), _state(_spec(goal, ("d",))), poses).failure is False
    assert _judge(_rules(), _state(_spec(goal, ("d",))), poses) == StepResult(
        False, True, "'a' was put onto distractor 'd'", 1)


def test_the_at_end_rule_compares_yaw_where_the_task_does() -> None:
    goal = (Goal("a", (Target(0.5, 0.0),), rot_eps=0.25, symmetry=2 * math.pi),)
    # a is at its target; d is out of the target's reach but within eps of a, turned away from it
    poses = {"a": TablePose(0.5, 0.06, 0.0, 0.0), "d": TablePose(0.5, 0.12, 0.0, 1.0)}
    at_end = {"distractor_check": "at_end"}
    assert _judge(_rules(**at_end, distractor_yaw=True), _state(_spec(goal, ("d",))), poses) == StepResult(
        True, False, "all goals achieved", 1)
    assert _judge(_rules(**at_end), _state(_spec(goal, ("d",))), poses) == StepResult(
        False, True, "'a' was put onto distractor 'd'", 1)


def test_check_solvable_rejects_a_start_within_the_margin_of_the_rule() -> None:
    goal = (Goal("a", (Target(0.5, 0.0),), eps=EIGHTH),)
    near = dataclasses.replace(_spec(goal, ("d",)), objects=(_object("a", TablePose(0.3, -0.4)),
                                                           _object("d", TablePose(0.5, 0.13))))
    with pytest.raises(SamplingError, match="unsolvable layout: distractor 'd' is at the target of 'a'"):
        _rules().check_solvable(near)
    clear = dataclasses.replace(near, objects=(near.objects[0], _object("d", TablePose(0.5, 0.14))))
    assert _rules().check_solvable(clear) is None
    assert _rules(distractor_check="at_end").check_solvable(near) is None
    assert _rules().check_solvable(dataclasses.replace(near, distractors=())) is None


def test_check_solvable_compares_yaw_where_the_task_does() -> None:
    goal = (Goal("a", (Target(0.5, 0.0),), rot_eps=0.25, symmetry=2 * math.pi),)
    turned = dataclasses.replace(_spec(goal, ("d",)), objects=(_object("a", TablePose(0.3, 0.0, 0.0, 0.0)),
                                                             _object("d", TablePose(0.3, 0.0, 0.0, 1.0))))
    assert _rules(distractor_yaw=True).check_solvable(turned) is None
    with pytest.raises(SamplingError, match=r"^unsolvable layout: 'a' was put onto distractor 'd'$"):
        _rules().check_solvable(turned)


def _object(key: str, pose: TablePose):
    from nlap_local.tasks.spec import ObjectSpec

    return ObjectSpec(key, "block", "red", pose, (0.05, 0.05, 0.05))


def test_into_is_a_position_goal_on_the_base_with_its_tolerance_and_phase() -> None:
    from nlap_local.tasks.common import into

    assert into("a", "base") == Goal("a", (Target(of="base"),), eps=0.1, phase=0)
    assert into("a", "base", 0.05, 2) == Goal("a", (Target(0.0, 0.0, None, "base"),), eps=0.05, phase=2)


def test_zones_include_their_edges() -> None:
    zone = Zone(0.25, 0.5, -0.125, 0.125)
    for x, y in [(0.25, 0.0), (0.5, 0.0), (0.375, -0.125), (0.375, 0.125)]:
        assert zone.contains(x, y), (x, y)
    for x, y in [(0.2499, 0.0), (0.5001, 0.0), (0.375, -0.1251), (0.375, 0.1251)]:
        assert not zone.contains(x, y), (x, y)


def test_param_reads_a_parameter_or_the_default() -> None:
    spec = _spec((), count=2, zone=None)
    assert spec.param("count") == 2 and spec.param("zone", 7) is None
    assert spec.param("missing") is None and spec.param("missing", 3) == 3


# -- the sweeps: blocks fully inside the zone, the constraint never touched

SWEEP_ZONE, LINE = Zone(0.4, 0.55, -0.1, 0.1), Zone(0.34, 0.38, -0.17, 0.17)
IN, MID, AWAY = TablePose(0.475, 0.0), TablePose(0.45, 0.2), TablePose(0.6, -0.3)


def test_a_blocks_sample_points_turn_with_it() -> None:
    from nlap_local.tasks.sweeping import sample_points

    def flat(pose: TablePose) -> list[float]:
        return [v for point in sample_points(pose) for v in point]

    d = 0.01 * math.sqrt(2)
    assert flat(TablePose(0.5, 0.0)) == pytest.approx([0.49, -0.01, 0.49, 0.01, 0.51, -0.01, 0.51, 0.01])
    assert flat(TablePose(0.5, 0.0, 0.0, math.pi / 4)) == pytest.approx([0.5, -d, 0.5 - d, 0.0, 0.5 + d, 0.0, 0.5, d],
                                                                          abs=1e-12)
    assert flat(TablePose(0.5, 0.0, 0.0, math.pi / 2)) == pytest.approx([0.51, -0.01, 0.49, -0.01, 0.51, 0.01, 0.49, 0.01])


def test_a_turned_block_on_the_zone_corner_is_judged_by_its_turned_points() -> None:
    from nlap_local.tasks.sweeping import all_inside, any_inside

    zone = Zone(0.4, 0.6, -0.1, 0.1)
    corner = TablePose(0.4 + 0.0121, 0.0, 0.0, math.pi / 4)  # the diamond's tip 2 mm out, the square's corners in
    assert not all_inside(corner, zone) and any_inside(corner, zone)
    assert all_inside(dataclasses.replace(corner, yaw=0.0), zone)
    outside = TablePose(0.4 - 0.0121, 0.0, 0.0, math.pi / 4)
    assert any_inside(outside, zone) and not any_inside(dataclasses.replace(outside, yaw=0.0), zone)


def _sweep(count: int, blocks: int = 2) -> tuple[object, EpisodeState]:
    goals = tuple(Goal(f"s{i}", zone=SWEEP_ZONE) for i in range(blocks))
    spec = _spec(goals, ("d",), count=count, zone=SWEEP_ZONE, constraint=LINE)
    return get_task("sweep_without_exceeding"), _state(spec)


def test_a_sweep_succeeds_at_exactly_the_count_and_counts_a_block_once() -> None:
    task, state = _sweep(1)
    poses = {"s0": AWAY, "s1": AWAY, "d": AWAY}
    assert _judge(task, state, poses) == StepResult(False, False, "0 of 1 blocks in the zone", 1)
    assert _judge(task, state, {**poses, "s0": IN}) == StepResult(True, False, "1 block(s) swept into the zone", 1)
    assert _judge(task, state, {**poses, "s0": MID}).success  # swept in once, it stays counted
    assert _judge(task, state, {**poses, "s1": IN}) == StepResult(False, True, "2 blocks swept in, 1 asked for", 1)


def test_a_block_on_the_zone_edge_is_not_in_and_one_touching_the_line_latches() -> None:
    task, state = _sweep(2)
    edge = TablePose(0.405, 0.0)  # two of its sample points are out of the zone
    poses = {"s0": edge, "s1": IN, "d": AWAY}
    assert _judge(task, state, poses) == StepResult(False, False, "1 of 2 blocks in the zone", 1)
    assert state.tracker.achieved == [False, True]
    touching = TablePose(0.3795 + 0.01, 0.0)  # one sample point 0.5 mm inside the line
    assert _judge(task, state, {**poses, "s0": touching}) == StepResult(False, True, "a swept block exceeded the line", 1)
    assert state.extra["violated"] is True
    assert _judge(task, state, {**poses, "s0": IN}).reason == "a swept block exceeded the line"


def test_a_distractor_entering_the_zone_fails_and_a_pending_block_may_not_leave() -> None:
    task, state = _sweep(2)
    poses = {"s0": IN, "s1": AWAY, "d": TablePose(0.405 + 0.005, 0.0)}
    assert _judge(task, state, poses) == StepResult(False, True, "a distractor block entered the zone", 1)
    task, state = _sweep(2)
    assert _judge(task, state, {"s0": IN, "s1": TablePose(0.8, 0.0), "d": AWAY}) == StepResult(
        False, True, "a swept block left the workspace", 1)
    task, state = _sweep(1)
    assert _judge(task, state, {"s0": IN, "s1": TablePose(0.8, 0.0), "d": AWAY}).success is False
    assert _judge(task, state, {"s0": TablePose(0.8, 0.0), "s1": AWAY, "d": AWAY}) == StepResult(
        True, False, "1 block(s) swept into the zone", 1)  # counted once, it may then leave


def test_a_sweep_spec_without_its_zones_is_refused() -> None:
    task, state = _sweep(1)
    for missing in ("zone", "constraint"):
        params = tuple(p for p in state.spec.params if p[0] != missing)
        broken = _state(dataclasses.replace(state.spec, params=params))
        with pytest.raises(AssertionError):
            task.evaluate(broken, {"s0": IN, "s1": AWAY, "d": AWAY}, [])


def test_the_sweep_watch_latches_the_constraint_during_a_push() -> None:
    class Pushing:
        def __init__(self, spec: EpisodeSpec) -> None:
            self.spec, self.state, self.at = spec, _state(spec), {"s0": AWAY, "s1": AWAY, "d": AWAY}
            self.reads = 0

        def poses(self) -> dict[str, TablePose]:
            self.reads += 1
            return self.at

    task, state = _sweep(1)
    episode = Pushing(state.spec)
    check = task.watch(episode)
    check()
    assert "violated" not in episode.state.extra
    episode.at = {**episode.at, "d": TablePose(0.36, 0.0)}  # a distractor on the line does not count
    check()
    assert "violated" not in episode.state.extra
    episode.at = {**episode.at, "s1": TablePose(0.36, 0.0)}
    check()
    assert episode.state.extra["violated"] is True
    reads = episode.reads
    episode.at = {**episode.at, "s1": AWAY}
    check()
    assert episode.state.extra["violated"] is True
    assert episode.reads == reads  # latched: no more pose reads during the push


def test_sweep_without_touching_names_its_verb() -> None:
    task = get_task("sweep_without_touching")
    _, state = _sweep(1)
    result = _judge(task, state, {"s0": TablePose(0.36, 0.0), "s1": AWAY, "d": AWAY})
    assert result == StepResult(False, True, "a swept block touched the line", 1)


# -- the two memory tasks' own failures

def test_the_old_neighbour_reaching_the_base_first_fails() -> None:
    task = get_task("manipulate_old_neighbor")
    base = {"base": TablePose(0.5, 0.25)}
    goals = (Goal("dragged", (Target(of="base"),)), Goal("neighbor", (Target(of="base"),)))
    state = _state(_spec(goals), initial=base)
    poses = {"dragged": FAR, "neighbor": TablePose(0.5, 0.25)}
    assert _judge(task, state, poses) == StepResult(False, True, "the neighbour reached the base before the target", 1)
    state = _state(_spec(goals), initial=base)
    assert _judge(task, state, {"dragged": TablePose(0.5, 0.25), "neighbor": FAR}) == StepResult(
        False, False, "1 of 2 goals achieved", 1)
    assert _judge(task, state, {"dragged": TablePose(0.5, 0.25), "neighbor": TablePose(0.5, 0.25)}).success
    state = _state(_spec(goals), initial=base)
    assert _judge(task, state, {"dragged": TablePose(0.1, 0.0), "neighbor": TablePose(0.5, 0.25)}).reason == (
        "'dragged' left the workspace")  # the task's own failure does not hide the default one


def test_a_later_base_reached_early_fails_but_the_original_only_counts_last() -> None:
    task = get_task("pick_in_order_then_restore")
    bases = {"original": TablePose(0.3, 0.0), "first": TablePose(0.5, 0.0), "second": TablePose(0.5, 0.25),
             "third": TablePose(0.5, -0.25)}
    goals = (Goal("dragged", (Target(of="first"),), eps=0.05, phase=0),
             Goal("dragged", (Target(of="second"),), eps=0.05, phase=1),
             Goal("dragged", (Target(of="third"),), eps=0.05, phase=2),
             Goal("dragged", (Target(of="original"),), eps=0.05, phase=3))
    state = _state(_spec(goals), initial=bases)
    assert _judge(task, state, {"dragged": bases["original"]}) == StepResult(False, False, "0 of 4 goals achieved", 1)
    assert _judge(task, state, {"dragged": bases["second"]}) == StepResult(
        False, True, "a later base was reached before the current one", 1)
    state = _state(_spec(goals), initial=bases)
    assert _judge(task, state, {"dragged": bases["third"]}).reason == "a later base was reached before the current one"
    state = _state(_spec(goals), initial=bases)
    for step, (base, reason) in enumerate([("first", "1 of 4"), ("second", "2 of 4"), ("third", "3 of 4")], start=1):
        state.step = step
        assert _judge(task, state, {"dragged": bases[base]}) == StepResult(False, False, f"{reason} goals achieved",
                                                                             step)
    state.step = 4
    assert _judge(task, state, {"dragged": bases["original"]}) == StepResult(True, False, "all goals achieved", 4)
    state = _state(_spec(goals), initial=bases)
    assert _judge(task, state, {"dragged": TablePose(0.9, 0.0)}).reason == "'dragged' left the workspace"
