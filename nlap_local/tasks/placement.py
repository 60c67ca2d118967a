"""The spec's random placement sampler (1.8) on a pure-numpy occupancy grid, so specs need no simulator."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from nlap_local.core.errors import NlapError
from nlap_local.sim.vocab import HEIGHTMAP_PIXEL, SHAPES
from nlap_local.tasks.spec import ObjectSpec, TablePose

X_MIN, X_MAX, Y_MIN, Y_MAX = 0.25, 0.75, -0.5, 0.5
ROWS = round((Y_MAX - Y_MIN) / HEIGHTMAP_PIXEL)  # 320, indexed by y
COLS = round((X_MAX - X_MIN) / HEIGHTMAP_PIXEL)  # 160, indexed by x
MAX_TRIES = 10


class SamplingError(NlapError):
    """No collision-free pose was found; the task redraws the whole episode."""


def footprint(obj: ObjectSpec) -> tuple[float, float, float, float]:
    """(centre x, centre y, length along the body x axis, along its y axis) of the object's real geometry.

    Real rather than nominal extents: the original's free mask comes from the rendered heightmap.
    """
    info = SHAPES[obj.shape]
    sx, sy = info.real_size[0] * obj.scale[0], info.real_size[1] * obj.scale[1]
    if info.family in ("prop",) or obj.shape == "container":
        sx, sy = obj.size[0], obj.size[1]
    c, s = math.cos(obj.pose.yaw), math.sin(obj.pose.yaw)
    vx, vy = info.visual_center
    return (obj.pose.x + c * vx - s * vy, obj.pose.y + s * vx + c * vy, sx, sy)


def hollow_conflict(a: ObjectSpec | tuple[TablePose, tuple[float, float, float]], b: ObjectSpec) -> bool:
    """Spec 1.8's "hollow object" test on nominal sizes: would the two centres be too close?"""
    pose_a, size_a = (a.pose, a.size) if isinstance(a, ObjectSpec) else a
    dist = math.hypot(pose_a.x - b.pose.x, pose_a.y - b.pose.y)
    limit = max((size_a[0] + b.size[0]) / 2 + 0.01, (size_a[1] + b.size[1]) / 2 + 0.01)
    return dist <= limit


class Occupancy:
    """The workspace as a 320 x 160 grid of pixels occupied by the objects placed so far."""

    def __init__(self) -> None:
        self.grid = np.zeros((ROWS, COLS), dtype=bool)
        ys = Y_MIN + (np.arange(ROWS) + 0.5) * HEIGHTMAP_PIXEL
        xs = X_MIN + (np.arange(COLS) + 0.5) * HEIGHTMAP_PIXEL
        self._x, self._y = np.meshgrid(xs, ys)

    def add(self, obj: ObjectSpec) -> None:
        """Mark the object's rotated real footprint as occupied."""
        cx, cy, sx, sy = footprint(obj)
        c, s = math.cos(obj.pose.yaw), math.sin(obj.pose.yaw)
        dx, dy = self._x - cx, self._y - cy
        u, v = c * dx + s * dy, -s * dx + c * dy
        self.grid |= (np.abs(u) <= sx / 2) & (np.abs(v) <= sy / 2)

    def free_pixels(self, size: Sequence[float]) -> np.ndarray:
        """Indices (row, col) of pixels whose square neighbourhood of side ~ nominal diagonal is free."""
        blocked = self.grid.copy()
        blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
        half = round(math.hypot(size[0], size[1]) / HEIGHTMAP_PIXEL) // 2
        padded = np.pad(blocked, half, constant_values=True).astype(np.int32)
        sat = np.zeros((padded.shape[0] + 1, padded.shape[1] + 1), dtype=np.int32)
        sat[1:, 1:] = padded.cumsum(0).cumsum(1)
        k = 2 * half + 1
        window = sat[k:, k:] - sat[:-k, k:] - sat[k:, :-k] + sat[:-k, :-k]
        free = window == 0
        return np.argwhere(free)


def rest_z(shape: str, scale: Sequence[float] = (1.0, 1.0, 1.0), level: int = 0) -> float:
    """Height of the body origin of a shape resting on the table (or `level` same objects up a stack)."""
    info = SHAPES[shape]
    height = info.real_size[2] * scale[2]
    return level * height + (height / 2 if info.origin == "center" else 0.0)


def pixel_to_xy(row: int, col: int) -> tuple[float, float]:
    """Heightmap pixel -> table (x, y), as the spec maps them (1.1)."""
    return (X_MIN + col * HEIGHTMAP_PIXEL, Y_MIN + row * HEIGHTMAP_PIXEL)


def sample_size(rng: np.random.Generator, shape: str) -> tuple[float, float, float]:
    """A nominal size drawn uniformly inside the shape's ranges (fixed for most shapes)."""
    ranges = SHAPES[shape].size_range
    return tuple(lo if lo == hi else float(rng.uniform(lo, hi)) for lo, hi in ranges)  # type: ignore[return-value]


def sample_pose(rng: np.random.Generator, occupancy: Occupancy, size: Sequence[float],
                avoid: Sequence[ObjectSpec] = (), tries: int = MAX_TRIES) -> TablePose:
    """A random collision-free pose (uniform free pixel, yaw ~ U(0, 2pi)) not hollow-conflicting with `avoid`."""
    for _ in range(tries):
        free = occupancy.free_pixels(size)
        if len(free) == 0:
            break
        row, col = free[int(rng.integers(len(free)))]
        x, y = pixel_to_xy(int(row), int(col))
        pose = TablePose(x, y, size[2] / 2, float(rng.uniform(0, 2 * math.pi)))
        if not any(hollow_conflict((pose, tuple(size)), other) for other in avoid):  # type: ignore[arg-type]
            return pose
    raise SamplingError("no collision-free pose left on the table")
