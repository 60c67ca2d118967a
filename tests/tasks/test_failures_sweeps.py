"""Failing verdicts of the two sweep tasks: the line (and its mid-push latch), distractors, the count, the workspace."""

from __future__ import annotations

from nlap_local.env.actions import Action, PlanarPose, StepResult
from nlap_local.sim.types import BodyPose
from nlap_local.tasks import get_task
from nlap_local.tasks.episode import Episode
from nlap_local.tasks.spec import Zone
from nlap_local.tasks.sweeping import BLOCK, SweepTask, all_inside, any_inside, push_action

EXCEEDED = "a swept block exceeded the line"
TOUCHED = "a swept block touched the line"
DISTRACTOR = "a distractor block entered the zone"
LEFT = "a swept block left the workspace"
# a push through an empty corner: sweeps spawn every block at x >= 0.57 and the props have no collision
IDLE = Action(PlanarPose(0.3, -0.45), PlanarPose(0.3, -0.35))
HALF_GRID = 0.01  # the sample points sit +-1 cm from a block's centre (spec 5.12)


def sweep_task(name: str) -> SweepTask:
    task = get_task(name)
    assert isinstance(task, SweepTask)
    return task


def zones(episode: Episode) -> tuple[Zone, Zone]:
    zone, constraint = episode.spec.param("zone"), episode.spec.param("constraint")
    assert isinstance(zone, Zone) and isinstance(constraint, Zone)
    return zone, constraint


def put(episode: Episode, key: str, x: float, y: float) -> None:
    """Teleport a block (yaw 0, so its sample points are axis-aligned) and let it settle."""
    z = episode.spec.object_spec(key).pose.z
    episode.world.set_pose(episode.bodies[key], BodyPose.planar(x, y, z, 0.0))
    episode.world.settle()


def idle(episode: Episode) -> StepResult:
    """A step that moves nothing, so the verdict judges the scene as it is."""
    before = episode.poses()
    result = episode.step(IDLE)
    after = episode.poses()
    assert all(abs(after[k].x - p.x) < 1e-3 and abs(after[k].y - p.y) < 1e-3 for k, p in before.items())
    return result


def follow_route(task: SweepTask, episode: Episode, key: str) -> list[StepResult]:
    """Push `key` along the oracle planner's cheapest clear route into the zone until the episode is done."""
    found = task.cheapest(episode.spec, key, episode.poses())
    assert found is not None
    results = []
    for point in found[1]:
        results.append(episode.step(push_action(episode.poses()[key], point)))
        if results[-1].done:
            break
    return results


# -- sweep_without_exceeding (L1) --------------------------------------------------------------------------

# seed 8: one swept block and one distractor, one block asked for


def test_exceeding_a_push_across_the_line_fails_though_the_block_ends_clear_of_it() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    assert spec.param("count") == 1
    with task.build(spec) as episode:
        zone, line = zones(episode)
        block = episode.poses()["swept_1"]
        result = episode.step(push_action(block, (line.x_min - 0.04, block.y)))
        final = episode.poses()["swept_1"]
        # it ends behind the line, touching neither line nor zone: only the mid-push watch saw it cross
        assert final.x < line.x_min and not any_inside(final, line) and not any_inside(final, zone)
        assert episode.state.extra["violated"] is True
        assert result == StepResult(False, True, EXCEEDED, 1)
        assert result.done


def test_exceeding_a_block_pushed_onto_the_line_fails() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    with task.build(spec) as episode:
        _, line = zones(episode)
        block = episode.poses()["swept_1"]
        result = episode.step(push_action(block, ((line.x_min + line.x_max) / 2, block.y)))
        assert any_inside(episode.poses()["swept_1"], line)
        assert result == StepResult(False, True, EXCEEDED, 1)


def test_exceeding_one_sample_point_on_the_line_fails_and_one_just_clear_succeeds() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    for offset, expected in ((HALF_GRID - 0.004, StepResult(False, True, EXCEEDED, 1)),
                             (HALF_GRID + 0.004, StepResult(True, False, "1 block(s) swept into the zone", 1))):
        with task.build(spec) as episode:
            zone, line = zones(episode)
            put(episode, "swept_1", line.x_max + offset, 0.0)  # the zone starts where the line ends
            assert any_inside(episode.poses()["swept_1"], line) is (offset < HALF_GRID)
            assert all_inside(episode.poses()["swept_1"], zone) is (offset > HALF_GRID)
            assert idle(episode) == expected


def test_exceeding_a_block_with_a_sample_point_outside_the_zone_is_not_counted() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    with task.build(spec) as episode:
        zone, _ = zones(episode)
        put(episode, "swept_1", zone.x_max - HALF_GRID + 0.004, 0.0)  # most of it inside, the opening's side out
        assert any_inside(episode.poses()["swept_1"], zone) and not all_inside(episode.poses()["swept_1"], zone)
        assert idle(episode) == StepResult(False, False, "0 of 1 blocks in the zone", 1)
        put(episode, "swept_1", zone.x_max - HALF_GRID - 0.004, 0.0)
        assert idle(episode) == StepResult(True, False, "1 block(s) swept into the zone", 2)


def test_exceeding_a_distractor_pushed_into_the_zone_fails() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    with task.build(spec) as episode:
        results = follow_route(task, episode, "distractor_1")
        assert any_inside(episode.poses()["distractor_1"], zones(episode)[0])
        assert not any(r.done for r in results[:-1])
        assert results[-1] == StepResult(False, True, DISTRACTOR, len(results))


def test_exceeding_a_distractor_with_one_sample_point_in_the_zone_fails_and_just_outside_does_not() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    for offset, expected in ((HALF_GRID - 0.004, StepResult(False, True, DISTRACTOR, 1)),
                             (HALF_GRID + 0.004, StepResult(False, False, "0 of 1 blocks in the zone", 1))):
        with task.build(spec) as episode:
            zone, _ = zones(episode)
            put(episode, "distractor_1", zone.x_max + offset, 0.0)
            assert idle(episode) == expected


def test_exceeding_two_blocks_swept_in_by_one_push_when_one_is_asked_for_fails() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(5, "L1")
    # seed 5 asks for one of three; swept_3 and swept_1 lie in a row at y ~ 0.1, so one push carries both in
    assert spec.param("count") == 1
    with task.build(spec) as episode:
        zone, _ = zones(episode)
        block = episode.poses()["swept_3"]
        result = episode.step(push_action(block, (zone.x_max - 0.045, block.y)))
        poses = episode.poses()
        assert all_inside(poses["swept_1"], zone) and all_inside(poses["swept_3"], zone)
        assert result == StepResult(False, True, "2 blocks swept in, 1 asked for", 1)


def test_exceeding_a_swept_block_out_of_the_workspace_fails() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(8, "L1")
    with task.build(spec) as episode:
        # the blade stops 5 cm short of an end clipped to the action box, so no push reaches past x = 0.75:
        # the block is put there directly
        put(episode, "swept_1", 0.75 + BLOCK, 0.1)
        assert idle(episode) == StepResult(False, True, LEFT, 1)


def test_exceeding_too_few_blocks_is_not_done_and_then_runs_out_of_budget() -> None:
    task = sweep_task("sweep_without_exceeding")
    spec = task.sample(0, "L1")  # seed 0 asks for two of two
    assert spec.param("count") == 2
    with task.build(spec) as episode:
        route = follow_route(task, episode, "swept_1")
        assert route[-1] == StepResult(False, False, "1 of 2 blocks in the zone", len(route))
        waits = []
        while not episode.result.done:
            waits.append(idle(episode))
        assert [r.reason for r in waits[:-1]] == ["1 of 2 blocks in the zone"] * (len(waits) - 1)
        assert waits[-1] == StepResult(False, True, f"step budget of {spec.step_budget} used up", spec.step_budget)


# -- sweep_without_touching (L4) ---------------------------------------------------------------------------

# seed 2: one swept block and one distractor, one block asked for


def test_touching_a_push_through_the_line_into_the_zone_fails_though_it_would_succeed_otherwise() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(2, "L4")
    assert spec.param("count") == 1
    with task.build(spec) as episode:
        zone, line = zones(episode)
        result = episode.step(push_action(episode.poses()["swept_1"], zone.center))
        final = episode.poses()["swept_1"]
        # the block ends fully inside the zone and off the line: only the mid-push watch saw it touch
        assert all_inside(final, zone) and not any_inside(final, line)
        assert episode.state.extra["violated"] is True
        assert result == StepResult(False, True, TOUCHED, 1)


def test_touching_a_block_pushed_onto_the_line_fails() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(2, "L4")
    with task.build(spec) as episode:
        _, line = zones(episode)
        block = episode.poses()["swept_1"]
        result = episode.step(push_action(block, ((line.x_min + line.x_max) / 2, block.y)))
        assert any_inside(episode.poses()["swept_1"], line)
        assert result == StepResult(False, True, TOUCHED, 1)


def test_touching_one_sample_point_on_the_line_fails_and_one_just_clear_does_not() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(2, "L4")
    for offset, expected in ((HALF_GRID - 0.004, StepResult(False, True, TOUCHED, 1)),
                             (HALF_GRID + 0.004, StepResult(False, False, "0 of 1 blocks in the zone", 1))):
        with task.build(spec) as episode:
            _, line = zones(episode)
            put(episode, "swept_1", line.x_max + offset, 0.0)  # in front of the line, outside the rectangle
            assert any_inside(episode.poses()["swept_1"], line) is (offset < HALF_GRID)
            assert idle(episode) == expected


def test_touching_a_block_with_a_sample_point_outside_the_zone_is_not_counted() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(2, "L4")
    with task.build(spec) as episode:
        zone, _ = zones(episode)
        x = zone.center[0]
        put(episode, "swept_1", x, zone.y_max - HALF_GRID + 0.004)  # across the rectangle's side wall
        assert any_inside(episode.poses()["swept_1"], zone) and not all_inside(episode.poses()["swept_1"], zone)
        assert idle(episode) == StepResult(False, False, "0 of 1 blocks in the zone", 1)
        put(episode, "swept_1", x, zone.y_max - HALF_GRID - 0.004)
        assert idle(episode) == StepResult(True, False, "1 block(s) swept into the zone", 2)


def test_touching_a_distractor_pushed_into_the_zone_fails() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(2, "L4")
    with task.build(spec) as episode:
        results = follow_route(task, episode, "distractor_1")
        assert any_inside(episode.poses()["distractor_1"], zones(episode)[0])
        assert not any(r.done for r in results[:-1])
        assert results[-1] == StepResult(False, True, DISTRACTOR, len(results))


def test_touching_two_blocks_in_when_one_is_asked_for_fails() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(5, "L4")  # seed 5 asks for one of three
    assert spec.param("count") == 1
    with task.build(spec) as episode:
        zone, _ = zones(episode)
        spots = task.spots(zone)
        put(episode, "swept_1", *spots[0])
        put(episode, "swept_2", *spots[1])
        assert all_inside(episode.poses()["swept_1"], zone) and all_inside(episode.poses()["swept_2"], zone)
        assert idle(episode) == StepResult(False, True, "2 blocks swept in, 1 asked for", 1)


def test_touching_a_swept_block_out_of_the_workspace_fails() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(2, "L4")
    with task.build(spec) as episode:
        put(episode, "swept_1", 0.75 + BLOCK, -0.1)  # beyond any push's reach, see the exceeding test
        assert idle(episode) == StepResult(False, True, LEFT, 1)


def test_touching_too_few_blocks_is_not_done_and_then_runs_out_of_budget() -> None:
    task = sweep_task("sweep_without_touching")
    spec = task.sample(0, "L4")  # seed 0 asks for two of two
    assert spec.param("count") == 2
    with task.build(spec) as episode:
        route = follow_route(task, episode, "swept_1")
        assert route[-1] == StepResult(False, False, "1 of 2 blocks in the zone", len(route))
        waits = []
        while not episode.result.done:
            waits.append(idle(episode))
        assert [r.reason for r in waits[:-1]] == ["1 of 2 blocks in the zone"] * (len(waits) - 1)
        assert waits[-1] == StepResult(False, True, f"step budget of {spec.step_budget} used up", spec.step_budget)
