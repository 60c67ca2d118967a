"""The 17 VIMA-Bench tasks: an explicit lazy table id -> "module:Class", with numbers and legacy aliases."""

from __future__ import annotations

from typing import TYPE_CHECKING

from nlap_local.core.registry import LazyRegistry

if TYPE_CHECKING:
    from nlap_local.tasks.base import Task

_P = "nlap_local.tasks."
TASKS = LazyRegistry("task", {
    "visual_manipulation": _P + "visual_manipulation:VisualManipulation",
    "scene_understanding": _P + "scene_understanding:SceneUnderstanding",
    "rotate": _P + "rotate:Rotate",
    "rearrange": _P + "rearrange:Rearrange",
    "rearrange_then_restore": _P + "rearrange_then_restore:RearrangeThenRestore",
    "novel_adj": _P + "novel_adj:NovelAdj",
    "novel_noun": _P + "novel_noun:NovelNoun",
    "novel_adj_and_noun": _P + "novel_adj_and_noun:NovelAdjAndNoun",
    "twist": _P + "twist:Twist",
    "follow_motion": _P + "follow_motion:FollowMotion",
    "follow_order": _P + "follow_order:FollowOrder",
    "sweep_without_exceeding": _P + "sweep_without_exceeding:SweepWithoutExceeding",
    "sweep_without_touching": _P + "sweep_without_touching:SweepWithoutTouching",
    "same_texture": _P + "same_texture:SameTexture",
    "same_shape": _P + "same_shape:SameShape",
    "manipulate_old_neighbor": _P + "manipulate_old_neighbor:ManipulateOldNeighbor",
    "pick_in_order_then_restore": _P + "pick_in_order_then_restore:PickInOrderThenRestore",
}, aliases={
    # VIMA-Bench's file/legacy names and the paper's spellings
    "same_color": "same_texture",
    "same_profile": "same_shape",
    "simple_manipulation": "visual_manipulation",
    "manipulate_old_neighbour": "manipulate_old_neighbor",
    # "task01" .. "task17"
    **{f"task{n:02d}": t for n, t in enumerate((
        "visual_manipulation", "scene_understanding", "rotate", "rearrange", "rearrange_then_restore", "novel_adj",
        "novel_noun", "novel_adj_and_noun", "twist", "follow_motion", "follow_order", "sweep_without_exceeding",
        "sweep_without_touching", "same_texture", "same_shape", "manipulate_old_neighbor",
        "pick_in_order_then_restore"), start=1)},
})
TASK_IDS: tuple[str, ...] = tuple(TASKS)
NUMBERS: dict[str, int] = {t: i for i, t in enumerate(TASK_IDS, start=1)}
# VIMA-Bench's code groups; "<group>/<name>" is accepted as a task name (spec 7.1).
GROUPS = ("instruction_following", "constraint_satisfaction", "novel_concept_grounding", "one_shot_imitation",
          "rearrangement", "require_memory", "require_reasoning")


def canonical(name: str) -> str:
    """The task id for an id, an alias, "taskNN", a number "1".."17" or "<group>/<id>"."""
    group, slash, rest = name.partition("/")
    if slash and group in GROUPS:
        name = rest
    if name.isdigit() and 1 <= int(name) <= len(TASK_IDS):
        return TASK_IDS[int(name) - 1]
    return TASKS.canonical(name)


def get_task(name: str) -> Task:
    """An instance of the task called `name` (see `canonical`); unknown names suggest the closest."""
    cls: type[Task] = TASKS.load(canonical(name))
    return cls()
