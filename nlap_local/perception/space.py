"""The LLM's space: the one mapping between front-image pixels, its 2048 x 1024 points and the table (pure numpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
from nlap_local.sim.camera import FRONT, IMAGE_HEIGHT, IMAGE_WIDTH
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW, SHAPES

# One front-image pixel is SCALE x SCALE units of the LLM's space (NLAP spec 3: 256 x 128 scaled by 8).
SCALE = SPACE_WIDTH // IMAGE_WIDTH
assert SCALE * IMAGE_HEIGHT == SPACE_HEIGHT
FULL_TURN = 360
# Measured over 16 random poses each (mean offset of the footprint centroid from the z = 0 mapping of the
# mask centroid): the bowl flares out, the pan's handle and rim sit high. h / 2 would be 0.0345 and 0.021.
MEASURED_CENTROID_HEIGHT = {"bowl": 0.060, "pan": 0.029}
# Both ends of every action are mapped through the table plane z = 0 (the front camera's ground
# homography, exact, nothing fitted), as NLAP.md section 3 says. A described centre is a pixel of the
# object's front-view mask; the line of sight through it meets the table under the visible surface, 0-3.5
# cm behind the object's centre (its visible height). Free objects collide as convex hulls, so a probe
# there picks the object: `python -m nlap_local.benchmarks.pick_probe` (277 free objects, 6 seeds of every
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


def pixel_to_space(row: float, col: float) -> tuple[float, float]:
    """Front-image pixel (row, col), as `CameraModel` indexes it, -> LLM space (x, y).

    Pixel (r, c) covers the square [8c, 8c + 8) x (1024 - 8r - 8, 1024 - 8r]: its centre is
    x = 8c + 4, y = 1024 - 8r - 4, so the space's edges are the image's outer edges.
    """
    return (col + 0.5) * SCALE, SPACE_HEIGHT - (row + 0.5) * SCALE


def space_to_pixel(x: float, y: float) -> tuple[float, float]:
    """LLM space (x, y) -> front-image pixel (row, col) as floats; the exact inverse of `pixel_to_space`."""
    return (SPACE_HEIGHT - y) / SCALE - 0.5, x / SCALE - 0.5


def space_to_table(x: float, y: float, height: float = 0.0) -> tuple[float, float]:
    """LLM space (x, y) -> the world (x, y) where the front camera's ray through it meets the plane z = height.

    The front camera looks down at 45 degrees, so a point `height` above the table appears `height`
    metres further from the camera: pass the height of what the coordinate points at (see
    `centroid_height`) to land under it; 0 gives the table point the ray hits.
    """
    row, col = space_to_pixel(x, y)
    point = FRONT.pixel_to_plane(np.array([[row, col]]), z=height)[0]
    return float(point[0]), float(point[1])


def table_to_space(x: float, y: float, z: float = 0.0) -> tuple[float, float]:
    """World point (x, y, z) -> LLM space (x, y): where the front camera shows it; inverse of `space_to_table`."""
    row, col = FRONT.project(np.array([[x, y, z]]))[0]
    return pixel_to_space(float(row), float(col))


def centroid_height(shape: str, scale_z: float = 1.0) -> float:
    """The height (m) whose front-camera ray through an object's mask centroid passes over its centre.

    A prism of height h seen at 45 degrees shows its top face shifted up by h and its front face in
    between, so its centroid is the image of its centre at h / 2 (measured within 1 mm for blocks,
    kit shapes and the container). Shapes wider at the top than at the base see more of their upper
    part: measured values replace h / 2 for those (MEASURED_CENTROID_HEIGHT).
    """
    if shape in MEASURED_CENTROID_HEIGHT:
        return MEASURED_CENTROID_HEIGHT[shape] * scale_z
    return SHAPES[shape].real_size[2] * scale_z / 2


def object_to_table(x: float, y: float, shape: str | None) -> tuple[float, float]:
    """Table (x, y) under an object a describer reported at LLM (x, y); `shape` None means a table point."""
    return space_to_table(x, y, 0.0 if shape is None or shape not in SHAPES else centroid_height(shape))


def action_point(x: float, y: float) -> TablePoint:
    """An LLM point as an action's end: mapped onto the table plane and clipped into the action box (spec 1.4)."""
    wx, wy = space_to_table(x, y, MAP_HEIGHT)
    cx = min(max(wx, ACTION_LOW[0]), ACTION_HIGH[0])
    cy = min(max(wy, ACTION_LOW[1]), ACTION_HIGH[1])
    return TablePoint(cx, cy, clipped=not (math.isclose(cx, wx) and math.isclose(cy, wy)))


def reachable_box() -> tuple[int, int, int, int]:
    """The action box's corners in LLM space: (x_min, y_min, x_max, y_max), rounded inwards."""
    corners = [table_to_space(wx, wy, MAP_HEIGHT) for wx in (ACTION_LOW[0], ACTION_HIGH[0])
               for wy in (ACTION_LOW[1], ACTION_HIGH[1])]
    xs, ys = [c[0] for c in corners], [c[1] for c in corners]
    return math.ceil(min(xs)), math.ceil(min(ys)), math.floor(max(xs)), math.floor(max(ys))


def rotation_degrees(yaw: float, symmetry: float | None) -> int:
    """World yaw (rad) -> the rotation a describer reports: integer degrees, clockwise seen from above.

    0 is the pose of a single-object prompt image (yaw pi/2: letters read upright in the top view);
    clockwise matches VIMA's "Rotate the {obj} 90 degrees" (target yaw = start yaw - angle). The value is
    folded into [0, period) where the shape repeats itself every `symmetry` radians; a shape that looks
    the same at every angle (symmetry 0) always reports 0.
    """
    if symmetry is not None and symmetry <= 0:
        return 0
    period = FULL_TURN if symmetry is None or symmetry >= 2 * math.pi - 1e-9 else math.degrees(symmetry)
    value = math.degrees(math.pi / 2 - yaw) % period
    out = math.floor(value + 0.5)
    return 0 if out >= round(period) else out


def rotation_to_yaw_delta(degrees: float) -> float:
    """A rotation in the describers' and VIMA's convention (degrees clockwise seen from above; the x-right,
    y-up space is the table turned by -90 degrees, so clockwise there too) -> the yaw change (rad)."""
    return -math.radians(degrees)


def plan_rotation(degrees: float) -> int:
    """A turn in degrees (clockwise from above) as the integer rotation a plan writes, in (-180, 180]."""
    value = round(degrees) % FULL_TURN
    return value - FULL_TURN if value > FULL_TURN // 2 else value


def yaw_delta_to_rotation(delta: float) -> int:
    """A yaw change (rad) as the integer rotation a plan writes, in (-180, 180]."""
    return plan_rotation(-math.degrees(delta))


def round_coordinate(value: float) -> int:
    """The one rounding rule of the space: to the nearest integer, halves up."""
    return math.floor(value + 0.5)


def round_point(x: float, y: float) -> tuple[int, int]:
    """A point's integer LLM coordinates (not clipped: a point outside the space stays outside)."""
    return round_coordinate(x), round_coordinate(y)


def in_space(x: float, y: float) -> tuple[int, int]:
    """A point's integer LLM coordinates, clipped into the space."""
    rx, ry = round_point(x, y)
    return min(max(rx, 0), SPACE_WIDTH), min(max(ry, 0), SPACE_HEIGHT)


def table_to_llm_point(x: float, y: float) -> tuple[int, int]:
    """A table point as the integer, in-space LLM point a model would write (the inverse of `action_point`)."""
    return in_space(*table_to_space(x, y, MAP_HEIGHT))
