"""The one mapping between front-image pixels, LLM space and the table, and the rotation convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nlap_local.perception import SPACE_HEIGHT, SPACE_WIDTH, space
from nlap_local.perception.space import (
    centroid_height,
    in_space,
    object_to_table,
    pixel_to_space,
    rotation_degrees,
    rotation_to_yaw_delta,
    space_to_pixel,
    space_to_table,
    table_to_space,
)
from nlap_local.sim.camera import FRONT
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW


def test_pixel_centres_and_image_edges() -> None:
    assert pixel_to_space(0, 0) == (4.0, SPACE_HEIGHT - 4.0)
    assert pixel_to_space(127, 255) == (SPACE_WIDTH - 4.0, 4.0)
    assert space_to_pixel(0, SPACE_HEIGHT) == (-0.5, -0.5)
    assert space_to_pixel(SPACE_WIDTH, 0) == (127.5, 255.5)


@pytest.mark.parametrize("row, col", [(0.0, 0.0), (63.0, 128.0), (12.25, 200.75), (127.0, 255.0)])
def test_pixel_space_round_trip(row: float, col: float) -> None:
    assert space_to_pixel(*pixel_to_space(row, col)) == pytest.approx((row, col), abs=1e-12)


def test_y_points_up_and_x_right_as_the_table_runs() -> None:
    """Right in the image is world +y; up in the image is toward the robot (smaller world x)."""
    x0, y0 = table_to_space(0.5, 0.0)
    x1, y1 = table_to_space(0.5, 0.2)
    x2, y2 = table_to_space(0.3, 0.0)
    assert x1 > x0 and y1 == pytest.approx(y0)
    assert y2 > y0 and x2 == pytest.approx(x0)
    # the optical axis meets the table at (0.41, 0, 0): pixel (63, 128) in the camera model
    assert table_to_space(0.41, 0.0) == pytest.approx(pixel_to_space(63, 128), abs=1e-6)


@pytest.mark.parametrize("point", [(0.25, -0.5, 0.0), (0.5, 0.0, 0.035), (0.75, 0.5, 0.0), (0.4, 0.31, 0.06)])
def test_space_table_round_trip_at_any_height(point: tuple[float, float, float]) -> None:
    x, y, z = point
    sx, sy = table_to_space(x, y, z)
    assert space_to_table(sx, sy, z) == pytest.approx((x, y), abs=1e-9)
    row, col = space_to_pixel(sx, sy)
    assert FRONT.project(np.array([point]))[0] == pytest.approx((row, col), abs=1e-9)


def test_the_whole_table_fits_in_the_space() -> None:
    for x in (0.25, 0.75):
        for y in (-0.5, 0.5):
            sx, sy = table_to_space(x, y)
            assert 0 <= sx <= SPACE_WIDTH and 0 <= sy <= SPACE_HEIGHT


def test_a_point_above_the_table_shows_farther_from_the_camera() -> None:
    """At 45 degrees, 1 cm of height moves the image as much as 1 cm of x toward the robot."""
    assert table_to_space(0.5, 0.1, 0.01) == pytest.approx(table_to_space(0.49, 0.1, 0.0), abs=0.01)


def test_centroid_heights() -> None:
    assert centroid_height("block") == pytest.approx(0.035)
    assert centroid_height("letter A") == pytest.approx(0.0327 / 2, abs=1e-4)
    assert centroid_height("bowl") == pytest.approx(0.060)
    assert centroid_height("block", 2.0) == pytest.approx(0.07)
    assert object_to_table(1000, 500, None) == space_to_table(1000, 500, 0.0)
    assert object_to_table(1000, 500, "not a shape") == space_to_table(1000, 500, 0.0)
    assert object_to_table(1000, 500, "block") == space_to_table(1000, 500, 0.035)


def test_rotation_convention() -> None:
    upright = math.pi / 2  # how single-object prompt images show every object
    assert rotation_degrees(upright, 2 * math.pi) == 0
    assert rotation_degrees(upright - math.radians(90), 2 * math.pi) == 90  # clockwise from above: yaw falls
    assert rotation_degrees(upright + math.radians(30), 2 * math.pi) == 330
    assert rotation_degrees(upright - math.radians(100), math.pi / 2) == 10  # folded by the symmetry
    assert rotation_degrees(upright - math.radians(359.8), None) == 0
    assert rotation_degrees(1.234, 0.0) == 0  # a ring looks the same at every angle
    assert rotation_to_yaw_delta(90) == pytest.approx(-math.pi / 2)
    before = 0.3
    after = before + rotation_to_yaw_delta(120)
    assert (rotation_degrees(after, None) - rotation_degrees(before, None)) % 360 == 120


def test_in_space_rounds_and_clips() -> None:
    assert in_space(10.5, 3.49) == (11, 3)
    assert in_space(-5, 2000) == (0, SPACE_HEIGHT)
    assert in_space(4000, -1) == (SPACE_WIDTH, 0)


def test_integer_round_trip_stays_under_5_mm_over_the_whole_workspace() -> None:
    worst = 0.0
    for x in np.linspace(ACTION_LOW[0], ACTION_HIGH[0], 41):
        for y in np.linspace(ACTION_LOW[1], ACTION_HIGH[1], 81):
            px, py = space.table_to_llm_point(float(x), float(y))  # what a model would write: integers
            back = space.action_point(px, py)
            worst = max(worst, math.dist((x, y), (back.x, back.y)))
    assert worst < 0.005
    assert worst < 0.001  # measured: one LLM unit is under 1 mm anywhere on the table


def test_float_round_trip_is_exact() -> None:
    for x, y in [(0.3, -0.4), (0.5, 0.0), (0.7, 0.45)]:
        sx, sy = space.table_to_space(x, y)
        assert space.space_to_table(sx, sy) == pytest.approx((x, y), abs=1e-9)


def test_axes_point_the_way_the_system_prompt_says() -> None:
    cx, cy = space.table_to_space(0.5, 0.0)
    right, _ = space.table_to_space(0.5, 0.2)  # world +y is picture right
    _, farther = space.table_to_space(0.4, 0.0)  # away from the front camera is picture up
    assert right > cx and farther > cy
    x0, y0, x1, y1 = space.reachable_box()
    assert 0 < x0 < x1 < 2048 and 0 < y0 < y1 < 1024


def test_points_outside_the_action_box_are_clipped_and_flagged() -> None:
    inside = space.action_point(1028, 388)
    assert not inside.clipped
    far = space.action_point(1028, 1000)  # beyond the reachable rows
    assert far.clipped and far.x == pytest.approx(ACTION_LOW[0])
    corner = space.action_point(0, 0)
    assert corner.clipped and (corner.x, corner.y) == pytest.approx((ACTION_HIGH[0], ACTION_LOW[1]))


def test_rotation_is_clockwise_degrees_and_round_trips() -> None:
    assert space.rotation_to_yaw_delta(90) == pytest.approx(-math.pi / 2)  # clockwise from above: yaw decreases
    for degrees in (-170, -45, 0, 30, 90, 180):
        assert space.yaw_delta_to_rotation(space.rotation_to_yaw_delta(degrees)) == degrees


def test_one_rounding_rule_halves_up_and_clipping_is_separate() -> None:
    assert space.round_point(1.5, 2.5) == (2, 3)  # a program's midpoint of two integers rounds up, as describers do
    assert space.round_point(-0.5, 2047.49) == (0, 2047)
    assert space.round_point(3000.4, -7.6) == (3000, -8)  # outside stays outside: the executor flags it
    assert space.in_space(3000.4, -7.6) == (2048, 0)
    assert space.table_to_llm_point(0.5, 0.0) == space.in_space(*space.table_to_space(0.5, 0.0))


def test_plan_rotation_is_in_the_half_open_turn() -> None:
    assert [space.plan_rotation(d) for d in (0, 180, 181, -180, 359.6, 540)] == [0, 180, -179, 180, 0, 180]


def test_the_reachable_box_in_llm_space() -> None:
    assert space.reachable_box() == (23, 33, 2033, 743)


def test_measured_centroid_heights_scale_with_the_object() -> None:
    assert centroid_height("bowl", 2.0) == pytest.approx(0.120)
    assert centroid_height("pan", 0.5) == pytest.approx(0.0145)


def test_rotations_fold_into_small_symmetry_periods() -> None:
    """A shape that repeats every 45 or 60 degrees reports its rotation within that period."""
    upright = math.pi / 2
    assert rotation_degrees(upright - math.radians(50), math.pi / 4) == 5
    assert rotation_degrees(upright - math.radians(70), math.pi / 3) == 10
    assert rotation_degrees(upright - math.radians(44.6), math.pi / 4) == 0  # rounds up to the full period
