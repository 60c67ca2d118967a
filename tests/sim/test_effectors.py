"""Suction pick-and-place and spatula sweep do what the spec says and report what happened."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nlap_local.core.angles import wrap_angle
from nlap_local.sim import effectors as fx
from nlap_local.sim.shapes import shape_geometry
from nlap_local.sim.types import BodyPose
from nlap_local.sim.vocab import SHAPES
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


KIT_SHAPES = [name for name, info in SHAPES.items() if info.family == "kit"]


def _world_polygon(world: World, body: int, poly: np.ndarray) -> np.ndarray:
    pose = world.pose(body)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return poly @ np.array([[c, s], [-s, c]]) + np.asarray(pose.xy)


def _inside(poly: np.ndarray, point: np.ndarray) -> bool:
    """Whether a point lies in a convex counter-clockwise polygon."""
    edges = np.roll(poly, -1, axis=0) - poly
    rel = point - poly
    return bool(np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0))


def _gap_point(world: World, body: int) -> tuple[float, float] | None:
    """A point inside the shape's convex hull but 4 mm clear of every piece (in a hole or between
    strokes) and of the hull's edge, as near the hull's middle as a 2 mm grid finds; None if convex."""
    geometry = world.geometry(body)
    pieces = [_world_polygon(world, body, f) for f in geometry.footprints]
    hull = _hull_outline(world, body)
    middle = hull.mean(axis=0)
    around = [np.array(off) for off in ((0, 0), (0.004, 0), (-0.004, 0), (0, 0.004), (0, -0.004))]

    def in_gap(p: np.ndarray) -> bool:
        return all(_inside(hull, p + o) and not any(_inside(poly, p + o) for poly in pieces) for o in around)

    steps = np.arange(-0.06, 0.06, 0.002)
    gaps = [p for p in (middle + np.array([dx, dy]) for dx in steps for dy in steps) if in_gap(p)]
    if not gaps:
        return None
    best = min(gaps, key=lambda p: float(np.linalg.norm(p - middle)))
    return (float(best[0]), float(best[1]))


def _hull_outline(world: World, body: int) -> np.ndarray:
    """The convex hull of the body's shape seen from above, in world (x, y), whether it is free or fixed."""
    obj = world.object(body)
    return _world_polygon(world, body, shape_geometry(obj.shape, obj.size, obj.scale, fixed=False).collision_footprints[0])


def _just_outside_hull(world: World, body: int, margin: float = 0.008) -> list[tuple[float, float]]:
    """The middle of every edge of the hull's outline, pushed `margin` outwards (the hull is
    counter-clockwise). 8 mm clears the few millimetres a settled body's slight tilt adds."""
    hull = _hull_outline(world, body)
    edges = np.roll(hull, -1, axis=0) - hull
    outward = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    return [(float(x), float(y)) for x, y in hull + edges / 2 + margin * outward]


HOLLOW = ["ring", "letter A", "letter E", "letter G", "letter M", "letter R", "letter T", "letter V",
          "L-shaped block", "cross", "heart", "star"]  # every kit shape whose hull spans a gap 8 mm wide


def test_the_hollow_list_is_every_concave_kit_shape(world: World) -> None:
    concave = []
    for shape in KIT_SHAPES:
        world.reset()
        body = world.spawn(shape, "red", BodyPose.planar(0.5, 0.0, 0.018, 0.4)).body_id
        if _gap_point(world, body) is not None:
            concave.append(shape)
    assert sorted(concave) == sorted(HOLLOW)


@pytest.mark.parametrize("shape", HOLLOW)
def test_a_free_hollow_shape_is_picked_in_its_gap_and_missed_just_outside_its_hull(world: World, shape: str) -> None:
    """Spec 1.5: a free body collides as its mesh's convex hull, so the probe lands on the hull over a
    hole or between strokes (the original's behaviour), and only a point outside the hull misses."""
    world.reset()
    body = world.spawn(shape, "red", BodyPose.planar(0.5, 0.0, 0.018, 0.4)).body_id
    world.settle()
    gap = _gap_point(world, body)
    assert gap is not None
    outside = _just_outside_hull(world, body)
    before = world.pose(body)
    assert [fx.probe(world, point)[0] for point in outside] == [world.plane_id] * len(outside)
    missed = fx.pick_and_place(world, outside[0], (0.6, 0.3))
    assert missed.status == "nothing_picked" and missed.touched_id == world.plane_id
    assert world.pose(body) == before
    result = fx.pick_and_place(world, gap, (0.6, 0.3))
    assert result.status == "placed" and result.body_id == body
    offset = np.asarray(before.xy) - np.asarray(gap)
    assert math.dist(world.pose(body).xy, np.asarray((0.6, 0.3)) + offset) < 0.01


@pytest.mark.parametrize("shape", ["ring", "letter V", "L-shaped block"])
def test_the_same_shape_as_a_fixed_base_keeps_its_gaps(world: World, shape: str) -> None:
    world.reset()
    body = world.spawn(shape, "red", BodyPose.planar(0.5, 0.0, 0.018, 0.4), fixed=True).body_id
    gap = _gap_point(world, body)
    assert gap is not None
    assert fx.probe(world, gap)[0] == world.plane_id


def test_the_frame_and_the_bowl_stay_hollow(world: World) -> None:
    world.reset()
    frame = world.spawn("frame", "blue", BodyPose.planar(0.4, -0.2, 0.0)).body_id
    bowl = world.spawn("bowl", "blue", BodyPose.planar(0.6, 0.2, 0.0)).body_id
    assert fx.probe(world, (0.4, -0.2))[0] == world.plane_id  # through the frame's middle
    hit, z = fx.probe(world, (0.6, 0.2))
    assert hit == bowl and z < 0.01  # the bowl's floor, not a lid over its rim
    assert frame != bowl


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
