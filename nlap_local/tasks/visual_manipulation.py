"""Task 01: put the pictured object into the pictured base."""

from __future__ import annotations

from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import add_distractor, base_and_dragged, distractor_pair, into
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec


class VisualManipulation(Task):
    """Simple object manipulation.

    Description: pick the object shown in the first image and place it into the base shown in the second.
    Randomizations: base shape/texture and pose; dragged shape/texture and pose (never on a frame or
        square); one distractor (shape, texture) pair from both pools, fixed if it is a base shape.
    Success conditions: the dragged object within 0.1 m of the base origin. Failure: the two-sided
        distractor rule (0.1 m, every step) or a goal object leaving the workspace.
    Prompt: "Put the {dragged_obj_1} into the {base_obj}." with both images in their real textures.
    """

    id = "visual_manipulation"
    number = 1
    title = "Simple Object Manipulation"
    version = 1
    oracle_max_steps = 3
    template = "Put the {dragged_obj_1} into the {base_obj}."
    gray_images = False
    distractor_avoids_shapes = False

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        base, dragged = base_and_dragged(draw)
        pairs = [(base.shape, base.texture), (dragged.shape, dragged.texture)]
        shapes = (base.shape, dragged.shape) if self.distractor_avoids_shapes else ()
        shape, texture = distractor_pair(draw, pairs, shapes)
        add_distractor(draw, "distractor", shape, texture, [dragged])
        prompt = fill(self.prompt_template(draw), {}, [
            object_image("dragged_obj_1", dragged, gray=self.gray_images),
            object_image("base_obj", base, gray=self.gray_images)])
        return self.episode(draw, seed, prompt, [into("dragged", "base")], ["distractor"])

    def prompt_template(self, draw: Draw) -> str:
        return self.template
