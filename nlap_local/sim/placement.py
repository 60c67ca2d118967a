"""Random non-overlapping placements on the workspace heightmap grid (spec 1.8), driven by a numpy Generator."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from nlap_local.sim.types import BodyPose
from nlap_local.sim.vocab import HEIGHTMAP_PIXEL, WORKSPACE_HIGH, WORKSPACE_LOW

ROWS = round((WORKSPACE_HIGH[1] - WORKSPACE_LOW[1]) / HEIGHTMAP_PIXEL)  # 320, indexed by y
COLS = round((WORKSPACE_HIGH[0] - WORKSPACE_LOW[0]) / HEIGHTMAP_PIXEL)  # 160, indexed by x


def pixel_to_xy(row: int | np.ndarray, col: int | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heightmap pixel -> table point (spec 1.1: row u -> y = -0.5 + u * px, column v -> x = 0.25 + v * px)."""
    return WORKSPACE_LOW[0] + np.asarray(col) * HEIGHTMAP_PIXEL, WORKSPACE_LOW[1] + np.asarray(row) * HEIGHTMAP_PIXEL


def _cell_centres() -> tuple[np.ndarray, np.ndarray]:
    xs, ys = pixel_to_xy(np.arange(ROWS)[:, None], np.arange(COLS)[None, :])
    return np.broadcast_to(xs, (ROWS, COLS)), np.broadcast_to(ys, (ROWS, COLS))


def occupancy(footprints: Iterable[np.ndarray]) -> np.ndarray:
    """(320, 160) bool grid: True where some footprint polygon (world x, y, convex) covers the cell."""
    grid = np.zeros((ROWS, COLS), dtype=bool)
    xs, ys = _cell_centres()
    for poly in footprints:
        p = np.asarray(poly, float)
        if len(p) < 3:
            continue
        c0, r0 = (int(max(v, 0)) for v in np.floor((p.min(axis=0) - WORKSPACE_LOW[:2]) / HEIGHTMAP_PIXEL))
        c1, r1 = (int(v) + 2 for v in np.ceil((p.max(axis=0) - WORKSPACE_LOW[:2]) / HEIGHTMAP_PIXEL))
        if r0 >= ROWS or c0 >= COLS or r1 <= 0 or c1 <= 0:
            continue
        sx, sy = xs[r0:r1, c0:c1], ys[r0:r1, c0:c1]
        sign = 1.0 if _area(p) >= 0 else -1.0
        inside = np.ones(sx.shape, dtype=bool)
        for a, b in zip(p, np.roll(p, -1, axis=0), strict=True):
            inside &= sign * ((b[0] - a[0]) * (sy - a[1]) - (b[1] - a[1]) * (sx - a[0])) >= 0
        grid[r0:r1, c0:c1] |= inside
    return grid


def _area(p: np.ndarray) -> float:
    return 0.5 * float(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(np.roll(p[:, 0], -1), p[:, 1]))


def free_centres(occupied: np.ndarray, size: Sequence[float]) -> np.ndarray:
    """Cells where an object of nominal size (sx, sy, ...) may be centred: the free mask (border ring
    excluded) eroded by a square of side round(hypot(sx, sy) / pixel), as the original sampler does."""
    free = ~occupied
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    k = max(1, round(math.hypot(size[0], size[1]) / HEIGHTMAP_PIXEL))
    blocked = np.pad((~free).astype(np.int32), ((k, k), (k, k)), constant_values=1)
    sat = np.pad(blocked.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    lo = np.arange(ROWS) + k - k // 2
    lc = np.arange(COLS) + k - k // 2
    window = (sat[(lo + k)[:, None], (lc + k)[None, :]] - sat[lo[:, None], (lc + k)[None, :]]
              - sat[(lo + k)[:, None], lc[None, :]] + sat[lo[:, None], lc[None, :]])
    return window == 0


@dataclass(frozen=True)
class Placement:
    """A sampled pose plus the cell it came from."""

    pose: BodyPose
    cell: tuple[int, int]


def sample_placement(rng: np.random.Generator, occupied: np.ndarray, size: Sequence[float]) -> Placement | None:
    """A uniformly random admissible cell -> pose with z = sz / 2 and yaw ~ U(0, 2 pi); None when full."""
    cells = np.argwhere(free_centres(occupied, size))
    if len(cells) == 0:
        return None
    row, col = (int(v) for v in cells[rng.integers(len(cells))])
    x, y = pixel_to_xy(row, col)
    yaw = float(rng.uniform(0.0, 2 * math.pi))
    return Placement(BodyPose.planar(float(x), float(y), size[2] / 2, yaw), (row, col))


def hollow_conflict(pos1: Sequence[float], size1: Sequence[float], pos2: Sequence[float],
                    size2: Sequence[float]) -> bool:
    """Spec 1.8's "hollow object" test: centres closer than max((w1+w2)/2, (d1+d2)/2) + 1 cm conflict."""
    limit = max((size1[0] + size2[0]) / 2 + 0.01, (size1[1] + size2[1]) / 2 + 0.01)
    return math.dist(pos1[:2], pos2[:2]) <= limit
