"""Task 09: infer a hidden angle from before/after scenes and twist all objects of a named texture."""

from __future__ import annotations

import math

from nlap_local.sim.vocab import ASYMMETRIC_SHAPES
from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import ROT_EPS
from nlap_local.tasks.pools import ALL_TEXTURES, DRAGGED_OBJ_ASYMMETRIC, ONE_POOL_TRAINING_TEXTURES, Pools
from nlap_local.tasks.prompt import fill, resting, scene_image
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, PromptAsset, TablePose, Target

TEMPLATE = ('"Twist" is defined as rotating object a specific angle. For examples: '
            'From {before_twist_1} to {after_twist_1}. From {before_twist_2} to {after_twist_2}. '
            'From {before_twist_3} to {after_twist_3}. Now twist all {twist_obj_texture} objects.')


class Twist(Task):
    """Twist (novel concept grounding with a verb).

    Description: three before/after scene pairs show an object turned by a hidden angle; turn every
        object of the named texture by that angle, in place.
    Randomizations: angle from 30..330 degrees in 30 degree steps; 1 or 2 targets (shapes from the
        asymmetric pool, one shared texture) and 3 - n distractors in other textures; each example
        uses a target's shape in another texture at a random yaw and position.
    Success conditions: every target within 0.05 m of its start with yaw within 15 degrees of start
        yaw - angle. Failure: distractor rule with the yaw (0.05 m), workspace.
    Prompt: the "Twist" definition with before_twist_i / after_twist_i scene images and the texture name.
    """

    id = "twist"
    number = 9
    title = "Twist"
    version = 1
    oracle_max_steps = 5
    template = TEMPLATE
    distractor_yaw = True
    rotates = True
    default_pools = Pools(ASYMMETRIC_SHAPES, (), ALL_TEXTURES)
    training_shapes = DRAGGED_OBJ_ASYMMETRIC
    training_textures = ONE_POOL_TRAINING_TEXTURES
    novel_shapes = ("letter R",)

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        angle = math.pi / 6 * int(draw.rng.integers(1, 12))
        n = int(draw.rng.integers(1, 3))
        texture = draw.choice(p.dragged_textures)
        targets = [draw.add(f"target_{i + 1}", draw.choice(p.dragged_shapes), texture) for i in range(n)]
        for i in range(3 - n):
            draw.add(f"distractor_{i + 1}", draw.choice(p.dragged_shapes), draw.other(p.dragged_textures, [texture]))
        images: list[PromptAsset] = []
        for i in range(1, 4):
            images += self.example(draw, i, draw.choice(targets), angle)
        prompt = fill(self.template, {"twist_obj_texture": texture}, images)
        goals = [Goal(t.key, (Target(yaw=-angle, of=t.key),), eps=0.05, rot_eps=ROT_EPS, symmetry=2 * math.pi)
                 for t in targets]
        return self.episode(draw, seed, prompt, goals, [f"distractor_{i + 1}" for i in range(3 - n)], angle=angle)

    def example(self, draw: Draw, i: int, like: ObjectSpec, angle: float) -> list[PromptAsset]:
        """The before/after scenes of example i: `like`'s shape in another texture, turned by -angle."""
        texture = draw.other(draw.pools.dragged_textures, [like.texture])
        yaw = float(draw.rng.uniform(0, 2 * math.pi))
        x, y = float(draw.rng.uniform(0.4375, 0.5625)), float(draw.rng.uniform(-0.375, 0.375))
        obj = ObjectSpec(f"prompt_example_{i}", like.shape, texture, TablePose(x, y, 0.0, yaw), like.size)
        return [scene_image(f"before_twist_{i}", [resting(obj)]),
                scene_image(f"after_twist_{i}", [resting(obj, yaw=yaw - angle)])]
