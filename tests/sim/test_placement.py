"""The placement sampler: deterministic from its Generator, inside the workspace, never overlapping."""

from __future__ import annotations

import numpy as np

from nlap_local.sim.placement import COLS, ROWS, free_centres, hollow_conflict, occupancy, sample_placement
from nlap_local.sim.vocab import SHAPES
from nlap_local.sim.world import World

SHAPE_CYCLE = ("bowl", "block", "letter G", "frame", "heart", "container", "ring", "pan")


def _fill(world: World, rng: np.random.Generator, shapes: tuple[str, ...]) -> list[tuple[float, float, float]]:
    world.reset()
    out = []
    for shape in shapes:
        spot = sample_placement(rng, world.occupancy(), SHAPES[shape].nominal_size)
        if spot is None:
            continue
        world.spawn(shape, "red", spot.pose)
        out.append((*spot.pose.xy, spot.pose.yaw))
    return out


def test_same_generator_state_same_placements(world: World) -> None:
    a = _fill(world, np.random.default_rng(3), SHAPE_CYCLE)
    b = _fill(world, np.random.default_rng(3), SHAPE_CYCLE)
    c = _fill(world, np.random.default_rng(4), SHAPE_CYCLE)
    assert a == b and a != c


def test_placements_stay_inside_and_do_not_overlap(world: World) -> None:
    for seed in range(4):
        _fill(world, np.random.default_rng(seed), ("block", "letter A", "star", "round", "bowl", "frame"))
        masks = [world.occupancy([o.body_id]) for o in world.objects]
        total = np.sum(masks, axis=0)
        assert total.max() <= 1, f"seed {seed}: footprints overlap"
        for o in world.objects:
            x, y = world.pose(o.body_id).xy
            assert 0.25 <= x <= 0.75 and -0.5 <= y <= 0.5


def test_a_full_table_returns_none() -> None:
    rng = np.random.default_rng(0)
    full = np.ones((ROWS, COLS), dtype=bool)
    assert sample_placement(rng, full, (0.07, 0.07, 0.07)) is None
    assert free_centres(np.zeros((ROWS, COLS), dtype=bool), (0.07, 0.07, 0.0)).sum() > 0
    # an object larger than the workspace has nowhere to go
    assert sample_placement(rng, np.zeros((ROWS, COLS), dtype=bool), (0.7, 0.7, 0.0)) is None


def test_erosion_keeps_half_the_diagonal_from_others() -> None:
    occ = occupancy([np.array([[0.49, -0.01], [0.51, -0.01], [0.51, 0.01], [0.49, 0.01]])])
    free = free_centres(occ, (0.07, 0.07, 0.07))
    rows, cols = np.nonzero(free)
    xs, ys = 0.25 + cols * 0.003125, -0.5 + rows * 0.003125
    gap = np.maximum(np.abs(xs - 0.5) - 0.01, np.abs(ys) - 0.01)
    assert gap.min() > 0.03  # about half the 0.099 m diagonal of the block's nominal square


def test_hollow_conflict() -> None:
    assert hollow_conflict((0.5, 0.0), (0.225, 0.225), (0.6, 0.0), (0.07, 0.07))
    assert not hollow_conflict((0.5, 0.0), (0.225, 0.225), (0.5, 0.3), (0.07, 0.07))
