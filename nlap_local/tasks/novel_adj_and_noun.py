"""Task 08: novel_adj with the dragged object and the base named by made-up nouns (held out, L4)."""

from __future__ import annotations

from nlap_local.tasks.base import Draw
from nlap_local.tasks.common import add_distractor, distractor_pair
from nlap_local.tasks.novel_adj import NovelAdj
from nlap_local.tasks.novel_noun import NOUNS
from nlap_local.tasks.spec import ObjectSpec


class NovelAdjAndNoun(NovelAdj):
    """Novel concept grounding with an adjective and nouns.

    Description: as novel_adj, but the instruction names the dragged object and the base by nouns
        defined with their grey images.
    Randomizations: as novel_adj; two distinct nouns, the definitions' order; two more distractors with
        shapes other than the base's and the dragged object's (fixed if a base shape).
    Success conditions: the dragged object within 0.1 m of the base. Failure: distractor rule over the
        confusion object and both distractors (0.1 m, every step), workspace.
    Prompt: "This is a N1 {dragged_obj}." and "This is a N2 {base_obj}." (shuffled), then the novel_adj
        sentences ending "Put the {adv}{novel_adj} N1 into the N2."
    """

    id = "novel_adj_and_noun"
    number = 8
    title = "Novel Concept Grounding (adjectives and nouns)"
    version = 1
    levels = ("L4",)

    def prompt_template(self, draw: Draw) -> str:
        n1, n2 = draw.sample(NOUNS, 2)
        definitions = [f"This is a {n1} {{dragged_obj}}.", f"This is a {n2} {{base_obj}}."]
        if draw.rng.random() < 0.5:
            definitions.reverse()
        tail = self.template.replace("{dragged_obj} into the {base_obj}.", f"{n1} into the {n2}.")
        return " ".join([*definitions, tail])

    def more_distractors(self, draw: Draw, base: ObjectSpec, dragged: ObjectSpec) -> list[str]:
        keys = []
        for i in range(1, 3):
            shape, texture = distractor_pair(draw, exclude_shapes=[base.shape, dragged.shape])
            keys.append(add_distractor(draw, f"distractor_{i}", shape, texture, [dragged]).key)
        return keys
