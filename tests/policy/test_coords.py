"""The front-view <-> table mapping: exact round trips over the workspace, clipping, rotation convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nlap_local.policy import coords
from nlap_local.policy.perfect import space_point
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW


def test_integer_round_trip_stays_under_5_mm_over_the_whole_workspace() -> None:
    worst = 0.0
    for x in np.linspace(ACTION_LOW[0], ACTION_HIGH[0], 41):
        for y in np.linspace(ACTION_LOW[1], ACTION_HIGH[1], 81):
            p = space_point(float(x), float(y))  # what a model would write: integers
            back = coords.to_table(p["x"], p["y"])
            worst = max(worst, math.dist((x, y), (back.x, back.y)))
    assert worst < 0.005
    assert worst < 0.001  # measured: one LLM unit is under 1 mm anywhere on the table


def test_float_round_trip_is_exact() -> None:
    for x, y in [(0.3, -0.4), (0.5, 0.0), (0.7, 0.45)]:
        sx, sy = coords.world_to_space(x, y)
        assert coords.space_to_world(sx, sy) == pytest.approx((x, y), abs=1e-9)


def test_axes_point_the_way_the_system_prompt_says() -> None:
    cx, cy = coords.world_to_space(0.5, 0.0)
    right, _ = coords.world_to_space(0.5, 0.2)  # world +y is picture right
    _, farther = coords.world_to_space(0.4, 0.0)  # away from the front camera is picture up
    assert right > cx and farther > cy
    x0, y0, x1, y1 = coords.reachable_box()
    assert 0 < x0 < x1 < 2048 and 0 < y0 < y1 < 1024


def test_points_outside_the_action_box_are_clipped_and_flagged() -> None:
    inside = coords.to_table(1028, 388)
    assert not inside.clipped
    far = coords.to_table(1028, 1000)  # beyond the reachable rows
    assert far.clipped and far.x == pytest.approx(ACTION_LOW[0])
    corner = coords.to_table(0, 0)
    assert corner.clipped and (corner.x, corner.y) == pytest.approx((ACTION_HIGH[0], ACTION_LOW[1]))


def test_rotation_is_clockwise_degrees_and_round_trips() -> None:
    assert coords.yaw_from_rotation(90) == pytest.approx(-math.pi / 2)  # clockwise from above: yaw decreases
    for degrees in (-170, -45, 0, 30, 90, 180):
        assert coords.rotation_from_yaw(coords.yaw_from_rotation(degrees)) == degrees
