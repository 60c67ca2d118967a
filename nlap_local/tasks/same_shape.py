"""Task 15: put every object sharing the base's profile (square-like, circle-like) into the base."""

from __future__ import annotations

from nlap_local.sim.vocab import SHAPES
from nlap_local.tasks.base import Draw
from nlap_local.tasks.placement import SamplingError
from nlap_local.tasks.pools import NOVEL_SAME_SHAPE, SAME_SHAPE_DRAGGED
from nlap_local.tasks.same_texture import SameTexture
from nlap_local.tasks.spec import ObjectSpec


class SameShape(SameTexture):
    """Visual reasoning by profile.

    Description: two objects have the base's profile (square-like or circle-like); put both into it.
    Randomizations: the base shape, texture and pose; two target shapes of the base's profile with
        random textures; a distractor of another profile in a texture the targets do not use.
    Success conditions: both targets within 0.125 m of the base (0.0875 m for a bowl). Failure:
        distractor rule (same tolerance, every step), workspace.
    Prompt: "Put all objects with the same profile as {base_obj} into it."
    """

    id = "same_shape"
    number = 15
    title = "Visual Reasoning (same profile)"
    version = 1
    template = "Put all objects with the same profile as {base_obj} into it."
    levels = ("L1", "L2", "L3")
    training_shapes = SAME_SHAPE_DRAGGED
    novel_shapes = NOVEL_SAME_SHAPE

    def objects(self, draw: Draw, base: ObjectSpec) -> tuple[list[tuple[str, str]], tuple[str, str]]:
        p = draw.pools
        profile = SHAPES[base.shape].profile
        same = [s for s in p.dragged_shapes if SHAPES[s].profile == profile]
        different = [s for s in p.dragged_shapes if SHAPES[s].profile != profile]
        if not same or not different:
            raise SamplingError(f"no dragged shape with profile {profile}")
        targets = [(draw.choice(same), draw.choice(p.dragged_textures)) for _ in range(2)]
        texture = draw.other(p.dragged_textures, [t for _, t in targets])
        return targets, (draw.choice(different), texture)
