"""Task 14: put every object sharing the base's texture into the base (held out, L4)."""

from __future__ import annotations

from typing import ClassVar

from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import into
from nlap_local.tasks.placement import SamplingError
from nlap_local.tasks.pools import BASES_6, FIRST_HALF, SAME_PROFILE_19, SECOND_HALF, Pools
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec, ObjectSpec

BOWL_EPS, DEFAULT_EPS = 0.0875, 0.125


class SameTexture(Task):
    """Visual reasoning by texture.

    Description: two objects share the base's texture; put both into the base.
    Randomizations: the base shape, texture and pose; two target shapes in the base's texture; a
        distractor shape in another texture; nothing spawns near the base (hollow-object test).
    Success conditions: both targets within 0.125 m of the base (0.0875 m for a bowl, decided per
        episode, spec 9.8). Failure: distractor rule (same tolerance, every step), workspace.
    Prompt: "Put all objects with the same texture as {base_obj} into it."
    """

    id = "same_texture"
    example_task = "same_shape"
    number = 14
    title = "Visual Reasoning (same texture)"
    version = 1
    oracle_max_steps = 4
    moves_unnamed = True
    template = "Put all objects with the same texture as {base_obj} into it."
    levels: ClassVar[tuple[str, ...]] = ("L4",)  # annotated: same_shape, a subclass, has three
    default_pools = Pools(SAME_PROFILE_19, BASES_6, FIRST_HALF, SECOND_HALF)

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        base = draw.add("base", draw.choice(p.base_shapes), draw.choice(p.base_textures), fixed=True)
        targets, distractor = self.objects(draw, base)
        for i, (shape, texture) in enumerate(targets):
            draw.add(f"target_{i + 1}", shape, texture, avoid=[base])
        draw.add("distractor", *distractor, avoid=[base])
        eps = BOWL_EPS if base.shape == "bowl" else DEFAULT_EPS
        prompt = fill(self.template, {}, [object_image("base_obj", base)])
        goals = [into(f"target_{i + 1}", "base", eps=eps) for i in range(len(targets))]
        return self.episode(draw, seed, prompt, goals, ["distractor"], eps=eps)

    def objects(self, draw: Draw, base: ObjectSpec) -> tuple[list[tuple[str, str]], tuple[str, str]]:
        """Two targets with the base's texture, and a distractor with another texture."""
        p = draw.pools
        targets = [(draw.choice(p.dragged_shapes), base.texture) for _ in range(2)]
        others = [t for t in p.dragged_textures if t != base.texture]
        if not others:
            raise SamplingError("no distractor texture")
        return targets, (draw.choice(p.dragged_shapes), draw.choice(others))
