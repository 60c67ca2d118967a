"""World basics: body-id order, every shape and texture spawns and renders with its own id, determinism,
escape detection and bounded settle loops."""

from __future__ import annotations

import numpy as np
import pytest

from nlap_local.sim.placement import sample_placement
from nlap_local.sim.shapes import shape_geometry
from nlap_local.sim.types import BodyPose, SettleBudgetError, SimError
from nlap_local.sim.vocab import SHAPES, TEXTURES
from nlap_local.sim.world import World, WorldConfig

ALL_SHAPES = list(SHAPES)
ALL_TEXTURES = [*TEXTURES, "gray"]


@pytest.mark.parametrize("name", ALL_SHAPES)
def test_geometry_matches_the_real_sizes_of_the_spec(name: str) -> None:
    lo, hi = shape_geometry(name).bounds
    want = SHAPES[name].real_size
    size = hi - lo
    assert np.allclose(size[:2], want[:2], atol=0.011 if name == "container" else 0.004), (size, want)
    assert abs(size[2] - want[2]) < 0.003


def test_body_ids_follow_the_original_order() -> None:
    with World() as w:
        assert (w.plane_id, w.table_id, w.robot_ids) == (0, 1, (2, 3, 4))
        assert w.spawn("block", "red", BodyPose.planar(0.5, 0, 0.035)).body_id == 5
        w.reset(WorldConfig(end_effector="spatula"))
        assert w.spawn("small block", "red", BodyPose.planar(0.5, 0, 0.015)).body_id == 4


def _grid_spawn(world: World, items: list[tuple[str, str]], spacing: float) -> dict[int, tuple[str, str]]:
    world.reset()
    cols = int(1.0 // spacing)
    out = {}
    for k, (shape, texture) in enumerate(items):
        x, y = 0.3 + spacing * (k // cols), -0.45 + spacing * (k % cols)
        z = max(SHAPES[shape].nominal_size[2] / 2, 0.0)
        out[world.spawn(shape, texture, BodyPose.planar(x, y, z)).body_id] = (shape, texture)
    return out


def test_every_shape_appears_in_both_views_with_its_own_id(world: World) -> None:
    for batch in (ALL_SHAPES[:12], ALL_SHAPES[12:21], ALL_SHAPES[21:]):
        textures = [ALL_TEXTURES[k * 7 % len(ALL_TEXTURES)] for k in range(len(batch))]
        spacing = 0.25 if batch[0] in ("bowl",) else 0.16
        spawned = _grid_spawn(world, list(zip(batch, textures, strict=True)), spacing)
        for image in world.render_views().values():
            assert image.rgb.shape == (128, 256, 3) and image.rgb.dtype == np.uint8
            assert image.segm.shape == (128, 256) and image.segm.dtype == np.uint8
            present = set(np.unique(image.segm).tolist())
            assert set(spawned) <= present, [spawned[b] for b in set(spawned) - present]


def test_every_texture_spawns_and_renders(world: World) -> None:
    for start in range(0, len(ALL_TEXTURES), 30):
        names = ALL_TEXTURES[start:start + 30]
        spawned = _grid_spawn(world, [("block", n) for n in names], 0.1)
        top = world.render("top")
        for body in spawned:
            pixels = top.rgb[top.segm == body]
            assert len(pixels) > 20
        colours = {body: top.rgb[top.segm == body].mean(axis=0) for body in spawned}
        red = next(b for b, (_, t) in spawned.items() if t == "red") if "red" in names else None
        if red is not None:  # a plain colour renders as itself (shaded), red over green and blue
            assert colours[red][0] > 1.5 * colours[red][1]


def _random_scene(seed: int) -> tuple[list[BodyPose], dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    with World() as w:
        for shape in ("block", "letter R", "bowl", "star", "container", "heart"):
            spot = sample_placement(rng, w.occupancy(), SHAPES[shape].nominal_size)
            assert spot is not None
            w.spawn(shape, str(rng.choice(list(TEXTURES))), spot.pose)
        w.settle()
        images = w.render_views()
        return [w.pose(o.body_id) for o in w.objects], {
            f"{v}_{k}": getattr(im, k) for v, im in images.items() for k in ("rgb", "segm")}


def test_same_seed_same_poses_and_identical_images() -> None:
    poses_a, images_a = _random_scene(11)
    poses_b, images_b = _random_scene(11)
    poses_c, _ = _random_scene(12)
    assert poses_a == poses_b
    for key in images_a:
        assert np.array_equal(images_a[key], images_b[key]), key
    assert poses_a != poses_c


def test_escape_detection(world: World) -> None:
    world.reset()
    inside = world.spawn("block", "red", BodyPose.planar(0.5, 0.0, 0.035))
    outside = world.spawn("block", "red", BodyPose.planar(0.9, 0.0, 0.035))
    falling = world.spawn("block", "red", BodyPose.planar(0.5, 0.3, 0.035))
    world.set_pose(falling.body_id, BodyPose.planar(0.5, 0.3, -0.2))
    found = {e.body_id: e.reason for e in world.escaped()}
    assert found == {outside.body_id: "out_of_workspace", falling.body_id: "fell"}
    assert inside.body_id not in found


def test_settle_stops_at_its_budget(world: World) -> None:
    world.reset()
    world.spawn("block", "red", BodyPose.planar(0.5, 0.0, 0.25))  # a 25 cm drop takes far more than 5 steps
    report = world.settle(max_steps=5)
    assert (report.steps, report.settled) == (5, False) and report.moving
    with pytest.raises(SettleBudgetError, match="still moving after 5 physics steps"):
        world.settle(max_steps=5, strict=True)
    done = world.settle()
    assert done.settled and done.steps < 1000


def test_unknown_names_raise_a_user_facing_error(world: World) -> None:
    with pytest.raises(SimError, match="Unknown shape"):
        world.spawn("teapot", "red", BodyPose.planar(0.5, 0, 0))
    with pytest.raises(SimError, match="Unknown texture"):
        world.spawn("block", "chartreuse", BodyPose.planar(0.5, 0, 0))


def test_worlds_are_independent_clients() -> None:
    with World() as a, World() as b:
        assert a.client != b.client
        a.spawn("block", "red", BodyPose.planar(0.5, 0, 0.035))
        assert len(a.objects) == 1 and len(b.objects) == 0
        assert 5 not in set(np.unique(b.render("top").segm).tolist())


def test_a_descent_with_nothing_below_stops_at_its_budget() -> None:
    from nlap_local.sim.effectors import pick_and_place

    with World(WorldConfig(plane=False)) as w:
        w.spawn("block", "red", BodyPose.planar(0.5, 0.0, 0.035))
        with pytest.raises(SimError, match="found nothing to land on"):
            pick_and_place(w, (0.5, 0.0), (0.6, 0.2))
