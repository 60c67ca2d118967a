"""Task 13: sweep blocks into a rectangle whose opening is half blocked by a line (held out, L4)."""

from __future__ import annotations

from nlap_local.tasks.base import Draw
from nlap_local.tasks.spec import Zone
from nlap_local.tasks.sweeping import SweepTask

RECT_X, DEPTH, WIDTH = 0.39, 0.2 * 0.86, 0.2 * 1.5
LINE_X, LINE_LENGTH = RECT_X + DEPTH / 2 + 0.02, 0.25 * 0.75
LANE_Y = 0.122  # between the line's end (0.094) and the zone's side (0.15)
INNER_Y = 0.06
FINAL_X = (0.33, 0.38, 0.43)
STAGING_X = (0.565, 0.6, 0.64)


class SweepWithoutTouching(SweepTask):
    """Visual constraint satisfaction around an obstacle.

    Description: sweep the stated number of small blocks into the rectangle without any swept block
        touching the line that blocks the middle of its opening.
    Randomizations: as sweep_without_exceeding (distractors spread as widely as the swept blocks);
        the layout is fixed.
    Success conditions: exactly the asked number of swept blocks fully inside the rectangle, the line
        never touched, no distractor inside. Failure: the line touched, a distractor inside, too many
        blocks swept in, a swept block leaving the workspace.
    Prompt: "Sweep {det} {swept_obj} into {bounds} without touching {constraint}."
    """

    id = "sweep_without_touching"
    example_task = "sweep_without_exceeding"
    number = 13
    title = "Visual Constraint Satisfaction (obstacle)"
    version = 1
    oracle_max_steps = 14
    levels = ("L4",)
    template = "Sweep {det} {swept_obj} into {bounds} without touching {constraint}."
    verb = "touched"
    distractor_spread = 0.18
    rect_size = (DEPTH, WIDTH)
    rect_center = (RECT_X, 0.0)

    def line(self, draw: Draw) -> tuple[float, float, float]:
        return LINE_X, LINE_LENGTH, 0.04

    def zone(self, line_x: float) -> Zone:
        return Zone(RECT_X - DEPTH / 2, RECT_X + DEPTH / 2, -WIDTH / 2, WIDTH / 2)

    def spots(self, zone: Zone) -> list[tuple[float, float]]:
        return [(x, side * y) for x in FINAL_X for side in (-1, 1) for y in (INNER_Y, LANE_Y)]

    def direct_routes(self, start: tuple[float, float], spot: tuple[float, float]) -> list[list[tuple[float, float]]]:
        """Into the lane beside the line (straight, or from a staging point in front of it), then, for an
        inner spot, sideways off the lane so the lane stays free for the next block."""
        lane = LANE_Y if spot[1] > 0 else -LANE_Y
        entry = (spot[0], lane)
        tail = [] if abs(spot[1]) >= LANE_Y else [spot]
        stagings = sorted({*STAGING_X, max(0.56, start[0])})
        return [[entry, *tail], *([(sx, lane), entry, *tail] for sx in stagings)]

    def spot_cost(self, spot: tuple[float, float]) -> float:
        # deepest first, inner before lane: a block left in the lane would block the ones behind it
        return spot[0] + (0.0 if abs(spot[1]) < LANE_Y else 0.2)
