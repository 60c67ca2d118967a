"""`nlap bench sim`: medians of scene build, rendering and the two primitives, plus process memory."""

from __future__ import annotations

import resource
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nlap_local.sim import effectors
from nlap_local.sim.placement import sample_placement
from nlap_local.sim.types import BodyPose
from nlap_local.sim.vocab import DRAGGED_SHAPES, NORMAL_TEXTURES, SHAPES
from nlap_local.sim.world import World, WorldConfig

SCENE_SHAPES = ("block", "letter A", "ring", "bowl", "heart", "frame")


@dataclass(frozen=True)
class BenchRow:
    """One measured step: median and spread in milliseconds over `reps` repetitions, and its target."""

    name: str
    median_ms: float
    p10_ms: float
    p90_ms: float
    reps: int
    target_ms: float | None


def build_scene(world: World, rng: np.random.Generator, shapes: tuple[str, ...] = SCENE_SHAPES) -> None:
    """Reset the world and place one object per shape with the sampler, then settle (as a task reset does)."""
    world.reset()
    for shape in shapes:
        spot = sample_placement(rng, world.occupancy(), SHAPES[shape].nominal_size)
        if spot is not None:
            world.spawn(shape, str(rng.choice(NORMAL_TEXTURES)), spot.pose)
    world.settle()


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) * 1e3


def _row(name: str, samples: list[float], target: float | None) -> BenchRow:
    q = np.percentile(samples, [10, 90])
    return BenchRow(name, statistics.median(samples), float(q[0]), float(q[1]), len(samples), target)


def _pick_place_once(world: World, rng: np.random.Generator) -> float:
    build_scene(world, rng, ("bowl", "frame", "heart", "ring", "letter A"))
    block = world.spawn("block", "red", BodyPose.planar(0.45, 0.0, 0.035))
    world.settle()
    spot = sample_placement(rng, world.occupancy(), SHAPES["block"].nominal_size)
    target = spot.pose.xy if spot else (0.6, 0.3)
    start = world.pose(block.body_id).xy
    return _timed(lambda: effectors.pick_and_place(world, start, target, place_yaw=0.7))


def _push_once(world: World, rng: np.random.Generator) -> float:
    world.reset()
    for k in range(5):
        world.spawn("small block", "red", BodyPose.planar(0.35 + 0.02 * k, -0.1 + 0.04 * k, 0.015))
    world.settle()
    return _timed(lambda: effectors.push(world, (0.32, 0.0), (0.62, 0.1)))


def run(reps: int = 20, seed: int = 0) -> tuple[list[BenchRow], float]:
    """Measure every step `reps` times (after one warm-up that fills the asset caches); returns the rows and
    the process's peak RSS in MB."""
    rng = np.random.default_rng(seed)
    build, render, total, pick, sweep = [], [], [], [], []
    with World() as world, World(WorldConfig(end_effector="spatula")) as spatula_world:
        for shape in DRAGGED_SHAPES:  # warm the geometry, mesh and texture caches once
            world.spawn(shape, "red", BodyPose.planar(0.5, 0.0, 0.1))
        for k in range(reps + 1):
            b = _timed(lambda: build_scene(world, rng))
            r = _timed(lambda: world.render_views())
            p = _pick_place_once(world, rng)
            s = _push_once(spatula_world, rng)
            if k:
                build.append(b)
                render.append(r)
                total.append(b + r)
                pick.append(p)
                sweep.append(s)
    rows = [_row("scene build (6 objects, sampled + settled)", build, None),
            _row("render front + top (rgb + segm)", render, None),
            _row("build + both renders", total, 150.0),
            _row("pick-and-place (one)", pick, 300.0),
            _row("sweep (one push, 5 blocks)", sweep, 300.0)]
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return rows, rss_mb
