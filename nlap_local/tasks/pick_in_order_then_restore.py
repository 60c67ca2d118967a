"""Task 17: visit two pictured bases in order, then return the object to the base it started in."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from nlap_local.env.actions import StepResult
from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import into
from nlap_local.tasks.placement import rest_z, sample_size
from nlap_local.tasks.pools import BASES_5, DRAGGED_18, FIRST_HALF, SECOND_HALF, Pools
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec, TablePose

if TYPE_CHECKING:
    from nlap_local.tasks.episode import EpisodeState

GRID = tuple((x, y) for x in (0.375, 0.625) for y in (-0.25, 0.0, 0.25))
EPS = 0.05


class PickInOrderThenRestore(Task):
    """Memory: pick in order, then restore.

    Description: six same-shaped bases; move the object into the first pictured base, then the second,
        then back to the base it started in.
    Randomizations: the base shape and size (shared), six distinct base textures on a 2 x 3 grid; which
        base holds the object, which two are the targets (the other three are empty); the object's
        shape and texture.
    Success conditions: within 0.05 m of target 1, then target 2, then the original base, in order.
        Failure: a later goal met before the current one (the original base does not count while the
        final goal is pending), a goal object leaving the workspace.
    Prompt: "Put {dragged_obj} into {base_obj_1} then {base_obj_2}. Finally restore it into its original
        container."
    """

    id = "pick_in_order_then_restore"
    number = 17
    title = "Memory (pick in order, then restore)"
    version = 1
    oracle_max_steps = 4
    template = ("Put {dragged_obj} into {base_obj_1} then {base_obj_2}. Finally restore it into its original "
                "container.")
    distractor_check = "none"
    default_pools = Pools(DRAGGED_18, BASES_5, FIRST_HALF, SECOND_HALF)
    novel_bases = ("pallet",)

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        shape = draw.choice(p.base_shapes)
        size = sample_size(draw.rng, shape)
        textures = draw.sample(p.base_textures, 6)
        roles = ["original_base", "target_base_1", "target_base_2", *(f"distractor_base_{i}" for i in (1, 2, 3))]
        order = draw.rng.permutation(6)
        bases = {}
        for role, cell, texture in zip(roles, (GRID[i] for i in order), textures, strict=True):
            bases[role] = draw.add(role, shape, texture, fixed=True, size=size,
                                   pose=TablePose(cell[0], cell[1], rest_z(shape), 0.0))
        original = bases["original_base"]
        d_shape = draw.choice(p.dragged_shapes)
        d_size = sample_size(draw.rng, d_shape)
        height = (2.0 if shape in ("bowl", "pallet") else 0.5) * d_size[2]
        dragged = draw.add("dragged", d_shape, draw.choice(p.dragged_textures), size=d_size,
                           pose=TablePose(original.pose.x, original.pose.y, height, 0.0))
        images = [object_image("dragged_obj", dragged), object_image("base_obj_1", bases["target_base_1"]),
                  object_image("base_obj_2", bases["target_base_2"])]
        goals = [into("dragged", "target_base_1", EPS, 0), into("dragged", "target_base_2", EPS, 1),
                 into("dragged", "original_base", EPS, 2)]
        return self.episode(draw, seed, fill(self.template, {}, images), goals)

    def evaluate(self, state: EpisodeState, poses: Mapping[str, TablePose], hit: Sequence[int]) -> StepResult:
        result = super().evaluate(state, poses, hit)
        tracker = state.tracker
        phase = tracker.phase()
        if result.failure or phase is None:
            return result
        # a later goal met early (the last one, the original base, only counts once it is current)
        for later in range(phase + 1, len(tracker.goals) - 1):
            if tracker.matches(later, poses["dragged"]):
                return StepResult(False, True, "a later base was reached before the current one", state.step)
        return result

