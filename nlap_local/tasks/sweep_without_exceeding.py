"""Task 12: sweep a number of blocks into a three-sided rectangle without crossing a line inside it."""

from __future__ import annotations

import numpy as np

from nlap_local.tasks.base import Draw
from nlap_local.tasks.spec import Zone
from nlap_local.tasks.sweeping import SweepTask

RECT_X, RECT_HALF = 0.41, 0.135
RECT_FAR = RECT_X + RECT_HALF  # the open side, x = 0.545


class SweepWithoutExceeding(SweepTask):
    """Visual constraint satisfaction.

    Description: with the spatula, sweep the stated number of small blocks into the rectangle's zone
        between the line and its opening, without any swept block reaching the line.
    Randomizations: 1-3 swept blocks (p = 0.5, 0.25, 0.25) and as many distractor blocks at the two
        spawn corners; the determiner (any/one/two/three up to n, or all); the line's x; textures.
    Success conditions: exactly the asked number of swept blocks fully inside the zone, the line never
        touched, no distractor in the zone. Failure: the line touched, a distractor in the zone, too
        many blocks swept in, a swept block leaving the workspace.
    Prompt: "Sweep {det} {swept_obj} into {bounds} without exceeding {constraint}." with the block image
        drawn seven times larger.
    """

    id = "sweep_without_exceeding"
    number = 12
    title = "Visual Constraint Satisfaction"
    version = 1
    oracle_max_steps = 8
    levels = ("L1", "L2")
    template = "Sweep {det} {swept_obj} into {bounds} without exceeding {constraint}."
    verb = "exceeded"
    distractor_spread = 0.09
    rect_size = (0.27, 0.27)
    rect_center = (RECT_X, 0.0)

    def line(self, draw: Draw) -> tuple[float, float, float]:
        depth = 2 * RECT_HALF
        return float(draw.rng.uniform(RECT_X - 0.25 * depth, RECT_X + 0.1 * depth)), 0.25 * 1.35, 0.04

    def zone(self, line_x: float) -> Zone:
        return Zone(line_x + 0.02, RECT_FAR, -RECT_HALF, RECT_HALF)

    def spots(self, zone: Zone) -> list[tuple[float, float]]:
        # 3.5 cm from the line side (an overshoot must not reach it), 4 cm from the opening (pushes stop
        # up to ~1.5 cm short)
        lo, hi = zone.x_min + 0.035, zone.x_max - 0.04
        xs = [(lo + hi) / 2] if hi - lo < 0.035 else list(np.linspace(lo, hi, int((hi - lo) / 0.035) + 1))
        return [(float(x), y / 100) for x in xs for y in range(-9, 10, 2)]  # |y| <= 0.09: diagonal pushes drift

    def spot_cost(self, spot: tuple[float, float]) -> float:
        # deeper first: a block left near the opening stands in the way of the ones still outside
        return spot[0]
