"""Task 02: put the object of a named texture, as pictured in a scene, into the base of a named texture."""

from __future__ import annotations

from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import add_distractor, base_and_dragged, into
from nlap_local.tasks.placement import SamplingError
from nlap_local.tasks.prompt import fill, resting, scene_image
from nlap_local.tasks.spec import EpisodeSpec, ObjectSpec


class SceneUnderstanding(Task):
    """Scene understanding.

    Description: the scene image shows the dragged object among another object; the text names the
        dragged object's texture and the base's texture.
    Randomizations: base and dragged textures (distinct), shapes and poses; the scene image redraws the
        dragged object at a new pose plus one scene-only distractor; one workspace distractor, with
        probability 0.5 a different dragged shape in the dragged texture, else the base's shape in
        another texture.
    Success conditions: the dragged object within 0.1 m of the base. Failure: distractor rule (0.1 m,
        every step), a goal object leaving the workspace.
    Prompt: "Put the {dragged_texture} object in {scene} into the {base_texture} object." with the two
        textures written as names and {scene} a scene image.
    """

    id = "scene_understanding"
    number = 2
    title = "Scene Understanding"
    version = 1
    oracle_max_steps = 3
    template = "Put the {dragged_texture} object in {scene} into the {base_texture} object."
    places_unnamed = True

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        base_tex, drag_tex = draw.choice(p.base_textures), draw.choice(p.dragged_textures)
        while drag_tex == base_tex:
            drag_tex = draw.choice(p.dragged_textures)
        base, dragged = base_and_dragged(draw, base_tex, drag_tex)
        if draw.rng.random() < 0.5:
            add_distractor(draw, "distractor", draw.other(p.dragged_shapes, [dragged.shape]), drag_tex, [dragged])
        else:
            add_distractor(draw, "distractor", base.shape, draw.other(p.base_textures, [base_tex]), [dragged])
        prompt = fill(self.template, {"dragged_texture": drag_tex, "base_texture": base_tex},
                      [scene_image("scene", self.scene(draw, dragged))])
        return self.episode(draw, seed, prompt, [into("dragged", "base")], ["distractor"])

    def scene(self, draw: Draw, dragged: ObjectSpec) -> list[ObjectSpec]:
        """A separate table with the dragged object at a new pose and one scene-only distractor."""
        p = draw.pools
        scene = Draw(draw.rng, p, draw.level)
        copy = scene.add("dragged", dragged.shape, dragged.texture, size=dragged.size)
        shapes = list(dict.fromkeys((*p.dragged_shapes, *p.base_shapes)))
        textures = [t for t in dict.fromkeys((*p.dragged_textures, *p.base_textures)) if t != dragged.texture]
        shape = draw.choice(shapes)
        if not textures:
            raise SamplingError("no texture left for the scene distractor")
        other = scene.add("prompt_scene_distractor", shape, draw.choice(textures),
                          fixed=shape in p.base_shapes, avoid=[copy] if shape in ("frame", "square") else [])
        return [resting(copy), resting(other)]
