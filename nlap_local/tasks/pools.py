"""The shape and texture pools the tasks draw from (spec 3.5, 5 and 6), as plain data; tasks pick theirs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from nlap_local.core.errors import UnknownNameError
from nlap_local.sim.vocab import NORMAL_TEXTURES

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

# (dragged, base) textures at L1 and at L2, which swaps the two colour sets (spec 6)
TRAINING_TEXTURES = ((COLOR_SET_1, COLOR_SET_2), (COLOR_SET_2, COLOR_SET_1))
# tasks with one texture pool keep the base pool at its default, which they never read
ONE_POOL_TRAINING_TEXTURES = ((COLOR_SET_1, SECOND_HALF), (COLOR_SET_2, SECOND_HALF))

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


def check_level(task: str | None, level: str, levels: Sequence[str] = ()) -> None:
    """Raise UnknownNameError unless `level` is a level and, given a task, one of its `levels`."""
    if level not in LEVEL_NAMES:
        raise UnknownNameError(f"Unknown level '{level}'. Known: {', '.join(LEVEL_NAMES)}.")
    if task is not None and level not in levels:
        raise UnknownNameError(f"Task '{task}' is not part of level {level}; it exists at {', '.join(levels)}.")
