"""Task 07: two made-up nouns are defined by grey pictures, then used in the instruction."""

from __future__ import annotations

from nlap_local.tasks.base import Draw
from nlap_local.tasks.visual_manipulation import VisualManipulation

NOUNS = ("dax", "blicket", "wug", "zup")


class NovelNoun(VisualManipulation):
    """Novel concept grounding with nouns.

    Description: as visual_manipulation, but the objects are named by novel nouns defined in the prompt.
    Randomizations: as visual_manipulation; the distractor shares the shape of neither the base nor the
        dragged object; two distinct nouns from dax/blicket/wug/zup; the order of the two definitions.
    Success conditions: the dragged object within 0.1 m of the base; distractor rule (0.1 m), workspace.
    Prompt: "This is a N1 {dragged_obj_1}." and "This is a N2 {base_obj}." in random order, then
        "Put a N1 into a N2."; both images in neutral grey.
    """

    id = "novel_noun"
    number = 7
    title = "Novel Concept Grounding (nouns)"
    version = 1
    template = "This is a N1 {dragged_obj_1}. This is a N2 {base_obj}. Put a N1 into a N2."
    gray_images = True
    distractor_avoids_shapes = True

    def prompt_template(self, draw: Draw) -> str:
        n1, n2 = draw.sample(NOUNS, 2)
        definitions = [f"This is a {n1} {{dragged_obj_1}}.", f"This is a {n2} {{base_obj}}."]
        if draw.rng.random() < 0.5:
            definitions.reverse()
        return " ".join([*definitions, f"Put a {n1} into a {n2}."])
