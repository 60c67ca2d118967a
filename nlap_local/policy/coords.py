"""The LLM's front-view space (2048 x 1024, y up) <-> table-plane world points, through the front camera."""

from __future__ import annotations

import math
from dataclasses import dataclass

from nlap_local.perception import space
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW

# Both ends of every action are mapped through the table plane z = 0 (the front camera's ground
# homography, exact, nothing fitted), as NLAP.md section 3 says. A described centre is a pixel of the
# object's front-view mask; the line of sight through it meets the table under the visible surface, 0-3.5
# cm behind the object's centre (its visible height). Free objects collide as convex hulls, so a probe
# there picks the object: `python -m nlap_local.policy.pick_probe` (277 free objects, 6 seeds of every
# task) hits 275 at z = 0 (the misses: two 3 cm sweep blocks), 277 at 1 cm and at each centroid height.
# Placing uses the same plane, so a pick-here / place-there pair between two described positions moves an
# object by exactly their difference, and a place on a described base lands within 4.5 cm of its centre.
MAP_HEIGHT = 0.0


@dataclass(frozen=True)
class TablePoint:
    """A world point on the table (m) and whether it had to be clipped into the action box."""

    x: float
    y: float
    clipped: bool = False


def space_to_world(x: float, y: float, z: float = MAP_HEIGHT) -> tuple[float, float]:
    """Where the line of sight through LLM point (x, y) meets the plane at height z (unclipped)."""
    return space.space_to_table(x, y, z)


def world_to_space(x: float, y: float, z: float = MAP_HEIGHT) -> tuple[float, float]:
    """The LLM-space point (floats) that shows world point (x, y, z)."""
    return space.table_to_space(x, y, z)


def to_table(x: float, y: float) -> TablePoint:
    """An LLM point mapped onto the table and clipped into the action box (spec 1.4)."""
    wx, wy = space_to_world(x, y)
    cx = min(max(wx, ACTION_LOW[0]), ACTION_HIGH[0])
    cy = min(max(wy, ACTION_LOW[1]), ACTION_HIGH[1])
    return TablePoint(cx, cy, clipped=not (math.isclose(cx, wx) and math.isclose(cy, wy)))


def to_space_int(x: float, y: float) -> tuple[int, int]:
    """A world table point as the integer LLM coordinates a model would write."""
    sx, sy = world_to_space(x, y)
    return round(sx), round(sy)


def reachable_box() -> tuple[int, int, int, int]:
    """The action box's corners in LLM space: (x_min, y_min, x_max, y_max), rounded inwards."""
    corners = [world_to_space(wx, wy) for wx in (ACTION_LOW[0], ACTION_HIGH[0]) for wy in (ACTION_LOW[1], ACTION_HIGH[1])]
    xs, ys = [c[0] for c in corners], [c[1] for c in corners]
    return math.ceil(min(xs)), math.ceil(min(ys)), math.floor(max(xs)), math.floor(max(ys))


def yaw_from_rotation(degrees: float) -> float:
    """The model's rotation (degrees clockwise seen from above, the describers' and VIMA's convention; the
    x-right, y-up space is the table turned by -90 degrees, so clockwise there too) -> yaw change (rad)."""
    return space.rotation_to_yaw_delta(degrees)


def rotation_from_yaw(delta: float) -> int:
    """A yaw change (rad) as the integer rotation a model writes, in (-180, 180]."""
    value = round(-math.degrees(delta)) % 360
    return value - 360 if value > 180 else value
