"""Stepping built episodes with hand-made actions: the verdicts an agent's mistakes must get."""

from __future__ import annotations

from nlap_local.env.actions import Action, PlanarPose
from nlap_local.tasks import get_task
from nlap_local.tasks.goals import Point
from nlap_local.tasks.sweeping import push_action


def test_putting_the_object_onto_the_distractor_fails_at_once() -> None:
    task = get_task("visual_manipulation")
    spec = task.sample(4, "L1")
    with task.build(spec) as episode:
        target = episode.poses()["distractor"]
        result = episode.step(episode.move_to("dragged", Point(target.x, target.y)))
        assert result.failure and not result.success and "distractor" in result.reason


def test_a_missed_pick_spends_a_step_and_the_budget_runs_out() -> None:
    task = get_task("rotate")
    spec = task.sample(2, "L1")
    with task.build(spec) as episode:
        poses = episode.poses()
        empty = (0.26, 0.49) if min(abs(p.y - 0.49) for p in poses.values()) > 0.1 else (0.26, -0.49)
        miss = Action(PlanarPose(*empty), PlanarPose(0.5, 0.0))
        results = [episode.step(miss) for _ in range(spec.step_budget)]
        assert all(not r.executed for r in results)
        assert not any(r.done for r in results[:-1])
        assert results[-1].failure and "budget" in results[-1].reason
        assert episode.state.step == spec.step_budget


def test_rotating_the_wrong_way_is_not_success() -> None:
    task = get_task("rotate")
    spec = task.sample(6, "L1")
    with task.build(spec) as episode:
        start = episode.poses()["dragged"]
        angle = float(spec.param("angle"))  # type: ignore[arg-type]
        wrong = episode.step(episode.move_to("dragged", Point(start.x, start.y, start.yaw + angle)))
        assert not wrong.success and not wrong.failure  # 30-150 degrees: the two turns differ by >= 60
        right = episode.step(episode.move_to("dragged", Point(start.x, start.y, start.yaw - angle)))
        assert right.success


def test_sweeping_a_block_across_the_line_fails() -> None:
    task = get_task("sweep_without_exceeding")
    spec = task.sample(1, "L1")
    constraint = spec.param("constraint")
    with task.build(spec) as episode:
        block = episode.poses()["swept_1"]
        beyond = (constraint.x_min - 0.05, 0.0)  # type: ignore[attr-defined]
        result = episode.step(push_action(block, beyond))
        assert result.failure and "line" in result.reason


def test_follow_order_fails_on_a_step_that_does_not_complete_the_next_move() -> None:
    task = get_task("follow_order")
    spec = task.sample(0, "L1")
    with task.build(spec) as episode:
        distractor = episode.poses()["distractor"]
        pick = episode.pick_point("distractor")
        result = episode.step(Action(PlanarPose(*pick), PlanarPose(distractor.x, distractor.y + 0.01)))
        assert result.failure and "next move" in result.reason
