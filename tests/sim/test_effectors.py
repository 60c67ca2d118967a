"""Suction pick-and-place and spatula sweep do what the spec says and report what happened."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nlap_local.sim import effectors as fx
from nlap_local.sim.types import BodyPose, wrap_angle
from nlap_local.sim.world import World


def _settled_block(world: World, x: float, y: float, yaw: float = 0.0, shape: str = "block") -> int:
    world.reset()
    body = world.spawn(shape, "red", BodyPose.planar(x, y, 0.035, yaw)).body_id
    world.settle()
    return body


@pytest.mark.parametrize(("place", "turn"), [((0.65, 0.3), 0.0), ((0.3, -0.4), math.radians(60)),
                                             ((0.55, 0.1), math.radians(-135))])
def test_pick_and_place_lands_within_1cm_and_turns_by_the_commanded_yaw(
        world: World, place: tuple[float, float], turn: float) -> None:
    body = _settled_block(world, 0.45, -0.1, yaw=0.3)
    before = world.pose(body)
    result = fx.pick_and_place(world, before.xy, place, pick_yaw=0.2, place_yaw=0.2 + turn)
    assert result.status == "placed" and result.body_id == body and result.settled
    after = world.pose(body)
    assert math.dist(after.xy, place) < 0.01
    assert abs(math.degrees(wrap_angle(after.yaw - before.yaw - turn))) < 3.0
    assert abs(after.position[2] - before.position[2]) < 0.003  # back on the table, not left hanging


def test_off_centre_pick_keeps_the_grasp_offset(world: World) -> None:
    body = _settled_block(world, 0.45, 0.0)
    result = fx.pick_and_place(world, (0.47, 0.01), (0.6, 0.2))
    assert result.status == "placed"
    assert math.dist(world.pose(body).xy, (0.58, 0.19)) < 0.01


def test_place_on_top_of_another_object_stacks(world: World) -> None:
    world.reset()
    bottom = world.spawn("block", "red", BodyPose.planar(0.6, 0.2, 0.035)).body_id
    top = world.spawn("block", "blue", BodyPose.planar(0.4, -0.2, 0.035)).body_id
    world.settle()
    result = fx.pick_and_place(world, (0.4, -0.2), (0.6, 0.2))
    assert result.status == "placed"
    assert world.pose(top).position[2] > world.pose(bottom).position[2] + 0.06


def test_place_into_a_container_rests_on_its_floor(world: World) -> None:
    world.reset()
    box = world.spawn("container", "blue", BodyPose.planar(0.6, 0.2, 0.025), size=(0.16, 0.16, 0.05)).body_id
    block = world.spawn("shorter block", "red", BodyPose.planar(0.4, -0.2, 0.015)).body_id
    world.settle()
    result = fx.pick_and_place(world, (0.4, -0.2), (0.6, 0.2))
    assert result.status == "placed"
    z = world.pose(block).position[2]
    floor = world.aabb(box)[0][2] + 0.002
    assert floor < z - 0.014 < floor + 0.004


def test_picking_an_empty_spot_reports_nothing_picked(world: World) -> None:
    body = _settled_block(world, 0.45, 0.0)
    before = world.pose(body)
    result = fx.pick_and_place(world, (0.65, 0.3), (0.45, 0.2))
    assert result.status == "nothing_picked" and result.body_id is None and not result.moved_something
    assert result.touched_id == world.plane_id
    assert world.pose(body) == before


def test_picking_the_hole_of_a_ring_fails_like_the_point_probe(world: World) -> None:
    world.reset()
    ring = world.spawn("ring", "red", BodyPose.planar(0.5, 0.0, 0.0)).body_id
    world.settle()
    assert fx.pick_and_place(world, (0.5, 0.0), (0.6, 0.3)).status == "nothing_picked"
    assert fx.pick_and_place(world, (0.5, 0.035), (0.6, 0.3)).status == "placed"
    assert math.dist(world.pose(ring).xy, (0.6, 0.265)) < 0.01


def test_fixed_bases_cannot_be_picked(world: World) -> None:
    world.reset()
    bowl = world.spawn("bowl", "blue", BodyPose.planar(0.5, 0.0, 0.0)).body_id
    cx, cy = 0.5, 0.0
    result = fx.pick_and_place(world, (cx + 0.03, cy), (0.3, 0.3))
    assert result.status == "fixed_object" and result.touched_id == bowl
    assert world.pose(bowl).xy == (0.5, 0.0)


def test_out_of_bounds_actions_are_reported_and_do_nothing(world: World) -> None:
    body = _settled_block(world, 0.45, 0.0)
    before = world.pose(body)
    result = fx.pick_and_place(world, (0.45, 0.0), (0.8, 0.0))
    assert result.status == "out_of_bounds" and "outside the action box" in result.message
    assert world.pose(body) == before


def test_sweep_moves_a_block_along_the_direction_without_lifting_it(spatula_world: World) -> None:
    w = spatula_world
    w.reset()
    block = w.spawn("small block", "red", BodyPose.planar(0.4, -0.1, 0.015)).body_id
    w.settle()
    before = np.array(w.pose(block).position)
    start, end = np.array([0.4, -0.1]), np.array([0.6, 0.05])
    direction = (end - start) / np.linalg.norm(end - start)
    result = fx.push(w, tuple(start), tuple(end))
    assert result.status == "pushed" and result.settled and not result.escaped
    after = np.array(w.pose(block).position)
    moved = after[:2] - before[:2]
    along = float(moved @ direction)
    across = float(abs(moved @ np.array([-direction[1], direction[0]])))
    # the blade stops 5 cm short of the end point; the block rides 1.5 cm + half the blade ahead of it
    assert 0.15 < along < 0.25 - 0.05 + 0.02 and across < 0.01
    assert abs(after[2] - before[2]) < 0.002


def test_sweep_never_lifts_the_block_during_the_push(spatula_world: World, monkeypatch: pytest.MonkeyPatch) -> None:
    w = spatula_world
    w.reset()
    block = w.spawn("small block", "red", BodyPose.planar(0.5, 0.0, 0.015)).body_id
    w.settle()
    z0 = w.pose(block).position[2]
    highest = z0
    real_step = fx.pb.stepSimulation

    def watching_step(*args: object, **kwargs: object) -> None:
        nonlocal highest
        real_step(*args, **kwargs)
        highest = max(highest, w.pose(block).position[2])

    monkeypatch.setattr(fx.pb, "stepSimulation", watching_step)
    result = fx.push(w, (0.5, 0.0), (0.5, 0.3))
    monkeypatch.undo()
    assert result.status == "pushed"
    assert highest - z0 < 0.003
    assert w.pose(block).position[1] > 0.2


def test_sweep_needs_a_spatula(world: World) -> None:
    from nlap_local.sim.types import SimError

    world.reset()
    with pytest.raises(SimError, match="no spatula"):
        fx.push(world, (0.4, 0.0), (0.6, 0.0))


@pytest.mark.parametrize("base", ["bowl", "frame", "container", "square", "pallet", "pan"])
def test_a_block_placed_on_any_base_lands_there(world: World, base: str) -> None:
    from nlap_local.sim.vocab import SHAPES

    world.reset()
    target = world.spawn(base, "blue", BodyPose.planar(0.6, 0.2, SHAPES[base].nominal_size[2] / 2, 0.3)).body_id
    block = world.spawn("shorter block", "red", BodyPose.planar(0.35, -0.3, 0.015)).body_id
    world.settle()
    result = fx.pick_and_place(world, (0.35, -0.3), (0.6, 0.2))
    assert result.status == "placed"
    assert math.dist(world.pose(block).xy, world.pose(target).xy) < 0.01


@pytest.mark.parametrize("shape", ["letter A", "letter G", "L-shaped block", "heart", "star"])
def test_kit_shapes_pick_at_a_stroke_and_turn(world: World, shape: str) -> None:
    world.reset()
    body = world.spawn(shape, "red", BodyPose.planar(0.45, -0.1, 0.018, 0.4)).body_id
    world.settle()
    before = world.pose(body)
    pick = next(tuple(p.mean(axis=0)) for p in world.footprints([body]) if fx.probe(world, p.mean(axis=0))[0] == body)
    result = fx.pick_and_place(world, pick, (0.6, 0.25), place_yaw=1.0)
    assert result.status == "placed"
    after = world.pose(body)
    assert abs(math.degrees(wrap_angle(after.yaw - before.yaw - 1.0))) < 3.0
    assert abs(after.orientation[0]) + abs(after.orientation[1]) < 0.02  # still flat


def test_a_block_released_onto_a_narrow_edge_is_reported_dropped(world: World) -> None:
    world.reset()
    world.spawn("small block", "red", BodyPose.planar(0.6, 0.2, 0.015))
    block = world.spawn("block", "blue", BodyPose.planar(0.4, -0.2, 0.035)).body_id
    world.settle()
    result = fx.pick_and_place(world, (0.4, -0.2), (0.63, 0.2))  # lands on the small block's edge and tips off
    assert result.status == "dropped" and result.body_id == block and result.moved_something
    assert math.dist(world.pose(block).xy, (0.63, 0.2)) > 0.02


def test_an_observer_sees_the_block_move_during_the_push(spatula_world: World) -> None:
    from nlap_local.sim.world import Observer

    w = spatula_world
    w.reset()
    block = w.spawn("small block", "red", BodyPose.planar(0.4, 0.0, 0.015)).body_id
    w.settle()
    seen: list[tuple[int, float]] = []
    result = fx.push(w, (0.4, 0.0), (0.4, 0.3), observer=Observer(lambda k: seen.append((k, w.pose(block).position[1]))))
    assert result.status == "pushed" and len(seen) >= 10
    ys = [y for _, y in seen]
    assert ys[0] < 0.01 < ys[len(ys) // 2] < ys[-1] + 1e-9  # progress is visible mid-push, not only at the end
    assert [k for k, _ in seen[:3]] == [25, 50, 75]
