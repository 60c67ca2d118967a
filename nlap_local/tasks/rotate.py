"""Task 03: rotate the pictured object by a stated angle, in place."""

from __future__ import annotations

import math

from nlap_local.sim.vocab import ASYMMETRIC_SHAPES
from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import ROT_EPS
from nlap_local.tasks.pools import ALL_TEXTURES, DRAGGED_OBJ_ASYMMETRIC, ONE_POOL_TRAINING_TEXTURES, Pools
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec, Goal, Target


class Rotate(Task):
    """Rotate.

    Description: turn the pictured object clockwise (seen from above) by the angle in the text,
        leaving it where it is.
    Randomizations: angle from 30, 60, 90, 120, 150 degrees; dragged shape (no rotational symmetry),
        texture and pose; one distractor of a shape from the same pool and another texture.
    Success conditions: the object within 0.1 m of its start and its yaw within 15 degrees of
        start yaw - angle. Failure: distractor rule with the yaw (0.1 m), workspace.
    Prompt: "Rotate the {dragged_obj} {angle_in_degree} degrees." with the angle as an integer.
    """

    id = "rotate"
    number = 3
    title = "Rotate"
    version = 1
    oracle_max_steps = 3
    template = "Rotate the {dragged_obj} {angle_in_degree} degrees."
    distractor_yaw = True
    rotates = True
    default_pools = Pools(ASYMMETRIC_SHAPES, (), ALL_TEXTURES)
    training_shapes = DRAGGED_OBJ_ASYMMETRIC
    training_textures = ONE_POOL_TRAINING_TEXTURES
    novel_shapes = ("letter R",)

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        steps = int(draw.rng.integers(1, 6))
        angle = math.pi / 6 * steps
        dragged = draw.add("dragged", draw.choice(p.dragged_shapes), draw.choice(p.dragged_textures))
        draw.add("distractor", draw.choice(p.dragged_shapes), draw.other(p.dragged_textures, [dragged.texture]))
        prompt = fill(self.template, {"angle_in_degree": str(30 * steps)}, [object_image("dragged_obj", dragged)])
        goal = Goal("dragged", (Target(yaw=-angle, of="dragged"),), eps=0.1, rot_eps=ROT_EPS,
                    symmetry=2 * math.pi)
        return self.episode(draw, seed, prompt, [goal], ["distractor"], angle=angle)
