"""Task 16: put an object into the base, then the object that used to be next to it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from nlap_local.env.actions import StepResult
from nlap_local.tasks.base import SPAWN_GAP, Draw, Task
from nlap_local.tasks.common import into
from nlap_local.tasks.placement import rest_z
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec, TablePose

if TYPE_CHECKING:
    from nlap_local.tasks.episode import EpisodeState

ROWS, COLS = (0.375, 0.5, 0.625), (-0.25, 0.0)
BASE_POSE = (0.5, 0.25)
# north = toward the robot = up in the images (smaller x); east = larger y
DIRECTIONS = {"north": (-1, 0), "south": (1, 0), "west": (0, -1), "east": (0, 1)}


class ManipulateOldNeighbor(Task):
    """Memory: manipulate the old neighbour.

    Description: after moving the pictured object into the base, move the object that was next to it
        (in the named direction) into the same base.
    Randomizations: the target cell of a 3 x 2 grid; a direction whose neighbour is in the grid; one
        other empty cell; distractors in the remaining three; six distinct (shape, texture) pairs; the
        base shape and texture (base at (0.5, 0.25)).
    Success conditions: target and neighbour within 0.1 m of the base. Failure: the neighbour reaching
        the base before the target, the distractor rule (0.1 m, every step), workspace.
    Prompt: "First put {dragged_obj} into {base_obj} then put the object that was previously at its
        {direction} into the same {base_obj}."
    """

    id = "manipulate_old_neighbor"
    number = 16
    title = "Memory (old neighbour)"
    version = 1
    oracle_max_steps = 4
    oracle_in_order = True
    moves_unnamed = True
    template = ("First put {dragged_obj} into {base_obj} then put the object that was previously at its "
                "{direction} into the same {base_obj}.")

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        cells = [(r, c) for r in range(len(ROWS)) for c in range(len(COLS))]
        target = cells[int(draw.rng.integers(len(cells)))]
        while True:
            direction = draw.choice(tuple(DIRECTIONS))
            dr, dc = DIRECTIONS[direction]
            neighbour = (target[0] + dr, target[1] + dc)
            if neighbour in cells:
                break
        rest = [c for c in cells if c not in (target, neighbour)]
        empty = rest.pop(int(draw.rng.integers(len(rest))))
        assert empty not in rest
        pairs = [(s, t) for s in p.dragged_shapes for t in p.dragged_textures]
        chosen = draw.sample(pairs, 2 + len(rest))
        base_shape = draw.choice(p.base_shapes)
        base = draw.add("base", base_shape, draw.choice(p.base_textures), fixed=True,
                        pose=TablePose(*BASE_POSE, rest_z(base_shape), 0.0))
        keys = ["dragged", "neighbor", *(f"distractor_{i + 1}" for i in range(len(rest)))]
        for key, cell, (shape, texture) in zip(keys, [target, neighbour, *rest], chosen, strict=True):
            draw.add(key, shape, texture, pose=TablePose(ROWS[cell[0]], COLS[cell[1]], rest_z(shape) + SPAWN_GAP, 0.0))
        dragged = draw.objects[1]
        prompt = fill(self.template, {"direction": direction},
                      [object_image("dragged_obj", dragged), object_image("base_obj", base)])
        goals = [into("dragged", "base"), into("neighbor", "base")]
        return self.episode(draw, seed, prompt, goals, keys[2:], direction=direction)

    def evaluate(self, state: EpisodeState, poses: Mapping[str, TablePose], hit: Sequence[int]) -> StepResult:
        result = super().evaluate(state, poses, hit)
        tracker = state.tracker
        if not result.failure and tracker.achieved[1] and not tracker.achieved[0]:
            return StepResult(False, True, "the neighbour reached the base before the target", state.step)
        return result

