"""Task 06: a made-up adjective is defined by three picture pairs, then used in the instruction."""

from __future__ import annotations

from dataclasses import dataclass

from nlap_local.sim.vocab import LIGHT_DARK_TEXTURES, lighter_darker
from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.common import base_and_dragged, into
from nlap_local.tasks.placement import SamplingError, sample_size
from nlap_local.tasks.pools import (
    BASES_6,
    COLOR_SET_1,
    COLOR_SET_1_WITH_DARK,
    COLOR_SET_2,
    COLOR_SUBSET_1_WITH_DARK,
    DRAGGED_18,
    NOVEL_ADJ_DRAGGED,
    SECOND_HALF,
    Pools,
)
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec, ObjectSpec, PromptAsset, TablePose

ADJECTIVES = ("daxer", "blicker", "modier", "kobar")
DEFINITIONS = {"height": ("shorter", "taller"), "color": ("lighter", "darker")}
UNIT = (1.0, 1.0, 1.0)
TEMPLATE = ("{demo_blicker_obj_1} is {novel_adj} than {demo_less_blicker_obj_1}. "
            "{demo_blicker_obj_2} is {novel_adj} than {demo_less_blicker_obj_2}. "
            "{demo_blicker_obj_3} is {novel_adj} than {demo_less_blicker_obj_3}. "
            "Put the {adv}{novel_adj} {dragged_obj} into the {base_obj}.")


@dataclass(frozen=True)
class Look:
    """How the blicker and the less-blicker version of an object differ: z scale and texture."""

    blicker_scale: tuple[float, float, float]
    other_scale: tuple[float, float, float]
    textured: bool  # colour definitions: the two versions get light/dark texture partners


def draw_look(draw: Draw) -> tuple[str, Look]:
    """The episode's meaning of the adjective: shorter/taller (z scale) or lighter/darker (texture)."""
    kind = draw.choice(("height", "color"))
    side = draw.choice(DEFINITIONS[kind])
    if kind == "color":
        return side, Look(UNIT, UNIT, True)
    short = float(draw.rng.uniform(0.3, 0.4))
    low, high = (1.0, 1.0, short), (1.0, 1.0, short + 2.0)
    return side, Look(low, high, False) if side == "shorter" else Look(high, low, False)


def pair_textures(draw: Draw, side: str, look: Look) -> tuple[str, str]:
    """(blicker texture, other texture): one texture twice, or a light/dark pair split by the side."""
    pool = draw.pools.dragged_textures
    if not look.textured:
        t = draw.choice(pool)
        return t, t
    paired = [t for t in pool if lighter_darker(t) in pool]  # keep both versions inside the partition
    if not paired:
        raise SamplingError("no texture with a lighter/darker partner in the pool")
    t = draw.choice(paired)
    partner = lighter_darker(t)
    assert partner is not None
    light, dark = (partner, t) if t.startswith("dark ") else (t, partner)
    return (light, dark) if side == "lighter" else (dark, light)


def demos(draw: Draw, side: str, look: Look) -> list[PromptAsset]:
    """Three support examples, each a blicker and a less-blicker object image of one shape."""
    out = []
    for i in range(1, 4):
        shape = draw.choice(draw.pools.dragged_shapes)
        t_b, t_o = pair_textures(draw, side, look)
        size = sample_size(draw.rng, shape)
        for name, tex, scale in ((f"demo_blicker_obj_{i}", t_b, look.blicker_scale),
                                 (f"demo_less_blicker_obj_{i}", t_o, look.other_scale)):
            obj = ObjectSpec(f"prompt_{name}", shape, tex, TablePose(0, 0), size, scale=scale)
            out.append(object_image(name, obj))
    return out


def workspace(draw: Draw, side: str, look: Look, less: bool) -> tuple[ObjectSpec, ObjectSpec]:
    """Base, dragged object and its same-shaped confusion object; the dragged one is the blicker unless less."""
    t_b, t_o = pair_textures(draw, side, look)
    drag_tex, conf_tex = (t_o, t_b) if less else (t_b, t_o)
    drag_scale, conf_scale = (look.other_scale, look.blicker_scale) if less else (look.blicker_scale, look.other_scale)
    base, dragged = base_and_dragged(draw, dragged_texture=drag_tex, scale=drag_scale)
    draw.add("confusion", dragged.shape, conf_tex, scale=conf_scale, size=dragged.size, avoid=draw.hollow())
    return base, dragged


class NovelAdj(Task):
    """Novel concept grounding with an adjective.

    Description: three image pairs define a made-up comparative; put the object it picks into the base.
    Randomizations: the adjective word; its meaning (shorter/taller by z scale, or lighter/darker by a
        texture's dark variant); "less " with probability 0.5; three support shapes and textures; the
        base, the dragged object and a same-shaped confusion object with the opposite property.
    Success conditions: the dragged object within 0.1 m of the base. Failure: distractor rule with the
        confusion object (0.1 m, every step), workspace.
    Prompt: three "{demo_blicker_obj_i} is {novel_adj} than {demo_less_blicker_obj_i}." sentences, then
        "Put the {adv}{novel_adj} {dragged_obj} into the {base_obj}." with grey dragged/base images.
    """

    id = "novel_adj"
    number = 6
    title = "Novel Concept Grounding (adjectives)"
    version = 1
    oracle_max_steps = 3
    template = TEMPLATE
    default_pools = Pools(DRAGGED_18, BASES_6, LIGHT_DARK_TEXTURES, SECOND_HALF)
    training_shapes = NOVEL_ADJ_DRAGGED
    training_textures = ((COLOR_SET_1_WITH_DARK, COLOR_SET_2), (COLOR_SUBSET_1_WITH_DARK, COLOR_SET_1))

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        adjective = draw.choice(ADJECTIVES)
        less = bool(draw.rng.random() < 0.5)
        side, look = draw_look(draw)
        images = demos(draw, side, look)
        base, dragged = workspace(draw, side, look, less)
        plain = ObjectSpec(dragged.key, dragged.shape, dragged.texture, dragged.pose, dragged.size)
        images += [object_image("dragged_obj", plain, gray=True), object_image("base_obj", base, gray=True)]
        words = {"novel_adj": adjective, "adv": "less " if less else ""}
        prompt = fill(self.prompt_template(draw), words, images)
        distractors = ["confusion", *self.more_distractors(draw, base, dragged)]
        return self.episode(draw, seed, prompt, [into("dragged", "base")], distractors, meaning=side, less=less)

    def prompt_template(self, draw: Draw) -> str:
        return self.template

    def more_distractors(self, draw: Draw, base: ObjectSpec, dragged: ObjectSpec) -> list[str]:
        return []
