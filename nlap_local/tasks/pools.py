"""Shape and texture pools per task and generalization level (spec 3.5, 5 and 6), as plain data."""

from __future__ import annotations

from dataclasses import dataclass, replace

from nlap_local.core.errors import UnknownNameError
from nlap_local.sim.vocab import ASYMMETRIC_SHAPES, LIGHT_DARK_TEXTURES, NORMAL_TEXTURES

LEVEL_NAMES = {
    "L1": "placement_generalization",
    "L2": "combinatorial_generalization",
    "L3": "novel_object_generalization",
    "L4": "novel_task_generalization",
}

FIRST_HALF = NORMAL_TEXTURES[: len(NORMAL_TEXTURES) // 2]
SECOND_HALF = NORMAL_TEXTURES[len(NORMAL_TEXTURES) // 2:]
ALL_TEXTURES = NORMAL_TEXTURES

# Task defaults (spec 5): used at L3/L4 for whatever the partition does not override.
DRAGGED_19 = ("block", "L-shaped block", "letter A", "letter E", "letter G", "letter M", "letter R", "letter T",
              "letter V", "cross", "diamond", "triangle", "flower", "heart", "hexagon", "pentagon", "ring",
              "round", "star")
DRAGGED_18 = DRAGGED_19[1:]
SAME_PROFILE_19 = ("shorter block", *DRAGGED_18)
BASES_6 = ("pan", "bowl", "frame", "square", "container", "pallet")
BASES_5 = ("bowl", "frame", "square", "container", "pallet")

# Training pools (spec 3.5).
DRAGGED_OBJ = ("letter A", "letter E", "letter G", "letter M", "letter T", "letter V", "block", "cross",
               "triangle", "flower", "heart", "ring", "pentagon", "L-shaped block")
DRAGGED_OBJ_ASYMMETRIC = ("letter A", "letter E", "letter G", "letter M", "letter T", "letter V", "heart",
                          "L-shaped block")
BASE_OBJ = ("bowl", "frame", "container", "square")
NOVEL_ADJ_DRAGGED = tuple(s for s in DRAGGED_OBJ if s != "block")
SAME_SHAPE_DRAGGED = ("shorter block", "letter A", "letter E", "letter G", "letter M", "letter T", "letter V",
                      "cross", "triangle", "flower", "heart", "ring", "pentagon", "L-shaped block")
COLOR_SET_1 = ("red", "green", "yellow", "granite", "polka dot", "tiger", "rainbow", "red and yellow stripe",
               "yellow and green stripe", "red and yellow polka dot", "red and green polka dot",
               "red and blue polka dot", "yellow and blue polka dot", "green and blue polka dot", "red swirl",
               "green swirl", "red paisley", "yellow paisley", "green paisley")
COLOR_SET_2 = ("blue", "purple", "cyan", "olive", "tiles", "wooden", "plastic", "checkerboard",
               "red and blue stripe", "yellow and blue stripe", "red and purple stripe", "yellow and purple stripe",
               "green and purple stripe", "blue and purple stripe", "yellow and purple polka dot",
               "green and purple polka dot", "blue and purple polka dot", "purple swirl", "blue swirl",
               "blue paisley")
COLOR_SET_1_WITH_DARK = (
    "red", "green", "yellow", "dark red", "dark green", "dark yellow", "red and yellow stripe",
    "yellow and green stripe", "red and yellow polka dot", "red and green polka dot", "red and blue polka dot",
    "yellow and blue polka dot", "green and blue polka dot", "red swirl", "green swirl",
    "dark red and yellow stripe", "dark yellow and green stripe", "dark red and yellow polka dot",
    "dark red and green polka dot", "dark red and blue polka dot", "dark yellow and blue polka dot",
    "dark green and blue polka dot", "dark red swirl", "dark green swirl")
COLOR_SUBSET_1_WITH_DARK = (
    "blue", "dark blue", "purple", "dark purple", "cyan", "dark cyan", "red and blue stripe",
    "dark red and blue stripe", "yellow and blue stripe", "dark yellow and blue stripe", "red and purple stripe",
    "dark red and purple stripe", "yellow and purple stripe", "dark yellow and purple stripe",
    "green and purple stripe", "dark green and purple stripe", "blue and purple stripe",
    "dark blue and purple stripe", "yellow and purple polka dot", "dark yellow and purple polka dot",
    "green and purple polka dot", "dark green and purple polka dot", "blue and purple polka dot",
    "dark blue and purple polka dot", "purple swirl", "dark purple swirl", "blue swirl", "dark blue swirl")

# Held out of training (spec 3.5): L3 swaps these in.
NOVEL_DRAGGED = ("letter R", "diamond", "hexagon", "round", "star")
NOVEL_BASES = ("pallet", "pan")
NOVEL_SAME_SHAPE = ("shorter block", *NOVEL_DRAGGED)


@dataclass(frozen=True)
class Pools:
    """What a task may draw from: dragged shapes, base shapes, and the two texture pools.

    Tasks with a single texture pool (rotate, rearrange, ...) read `dragged_textures`; sweeps read
    `dragged_textures` for the swept blocks and `base_textures` for the rectangle and line.
    """

    dragged_shapes: tuple[str, ...]
    base_shapes: tuple[str, ...] = ()
    dragged_textures: tuple[str, ...] = ALL_TEXTURES
    base_textures: tuple[str, ...] = SECOND_HALF


DEFAULTS: dict[str, Pools] = {
    "visual_manipulation": Pools(DRAGGED_19, BASES_6, FIRST_HALF, SECOND_HALF),
    "scene_understanding": Pools(DRAGGED_19, BASES_6, FIRST_HALF, SECOND_HALF),
    "rotate": Pools(ASYMMETRIC_SHAPES, (), ALL_TEXTURES),
    "rearrange": Pools(DRAGGED_19, (), ALL_TEXTURES),
    "rearrange_then_restore": Pools(DRAGGED_19, (), ALL_TEXTURES),
    "novel_adj": Pools(DRAGGED_18, BASES_6, LIGHT_DARK_TEXTURES, SECOND_HALF),
    "novel_noun": Pools(DRAGGED_19, BASES_6, FIRST_HALF, SECOND_HALF),
    "novel_adj_and_noun": Pools(DRAGGED_18, BASES_6, LIGHT_DARK_TEXTURES, SECOND_HALF),
    "twist": Pools(ASYMMETRIC_SHAPES, (), ALL_TEXTURES),
    "follow_motion": Pools(DRAGGED_19, (), ALL_TEXTURES),
    "follow_order": Pools(DRAGGED_19, (), ALL_TEXTURES),
    "sweep_without_exceeding": Pools(("small block",), (), FIRST_HALF, SECOND_HALF),
    "sweep_without_touching": Pools(("small block",), (), FIRST_HALF, SECOND_HALF),
    "same_texture": Pools(SAME_PROFILE_19, BASES_6, FIRST_HALF, SECOND_HALF),
    "same_shape": Pools(SAME_PROFILE_19, BASES_6, FIRST_HALF, SECOND_HALF),
    "manipulate_old_neighbor": Pools(DRAGGED_19, BASES_6, FIRST_HALF, SECOND_HALF),
    "pick_in_order_then_restore": Pools(DRAGGED_18, BASES_5, FIRST_HALF, SECOND_HALF),
}

TRAINING_TASKS = ("sweep_without_exceeding", "rotate", "scene_understanding", "visual_manipulation", "twist",
                  "novel_adj", "novel_noun", "follow_order", "rearrange", "manipulate_old_neighbor",
                  "pick_in_order_then_restore", "rearrange_then_restore", "same_shape")
HELD_OUT_TASKS = ("sweep_without_touching", "novel_adj_and_noun", "follow_motion", "same_texture")
LEVEL_TASKS: dict[str, tuple[str, ...]] = {
    "L1": TRAINING_TASKS,
    "L2": TRAINING_TASKS,
    "L3": tuple(t for t in TRAINING_TASKS if t != "sweep_without_exceeding"),
    "L4": HELD_OUT_TASKS,
}


def _l1(task: str, swap: bool) -> Pools:
    """Training pools (L1), or L2's with the two colour sets swapped."""
    drag, base = (COLOR_SET_2, COLOR_SET_1) if swap else (COLOR_SET_1, COLOR_SET_2)
    if task in ("rotate", "twist"):
        return Pools(DRAGGED_OBJ_ASYMMETRIC, (), drag)
    if task in ("follow_order", "rearrange", "rearrange_then_restore"):
        return Pools(DRAGGED_OBJ, (), drag)
    if task == "novel_adj":
        return Pools(NOVEL_ADJ_DRAGGED, BASE_OBJ, COLOR_SUBSET_1_WITH_DARK if swap else COLOR_SET_1_WITH_DARK, base)
    if task == "same_shape":
        return Pools(SAME_SHAPE_DRAGGED, BASE_OBJ, drag, base)
    if task == "sweep_without_exceeding":
        return Pools(("small block",), (), drag, base)
    return Pools(DRAGGED_OBJ, BASE_OBJ, drag, base)


def _l3(task: str) -> Pools:
    """Novel shapes and bases over the task's default textures."""
    default = DEFAULTS[task]
    shapes = {"rotate": ("letter R",), "twist": ("letter R",), "same_shape": NOVEL_SAME_SHAPE}.get(task, NOVEL_DRAGGED)
    bases = ("pallet",) if task == "pick_in_order_then_restore" else NOVEL_BASES
    return replace(default, dragged_shapes=shapes, base_shapes=bases if default.base_shapes else ())


def check_level(task: str, level: str) -> None:
    """Raise UnknownNameError unless `task` is evaluated at `level`."""
    if level not in LEVEL_TASKS:
        raise UnknownNameError(f"Unknown level '{level}'. Known: L1, L2, L3, L4.")
    if task not in LEVEL_TASKS[level]:
        have = ", ".join(lv for lv, tasks in LEVEL_TASKS.items() if task in tasks)
        raise UnknownNameError(f"Task '{task}' is not part of level {level}; it exists at {have}.")


def pools_for(task: str, level: str) -> Pools:
    """The pools task `task` draws from at `level` (L1..L4)."""
    check_level(task, level)
    if level in ("L1", "L2"):
        return _l1(task, swap=level == "L2")
    if level == "L3":
        return _l3(task)
    return DEFAULTS[task]


def levels_of(task: str) -> tuple[str, ...]:
    """The levels a task is evaluated at."""
    return tuple(lv for lv, tasks in LEVEL_TASKS.items() if task in tasks)
