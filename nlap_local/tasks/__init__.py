"""The 17 VIMA-Bench tasks: an explicit lazy table id -> "module:Class" in spec order, numbers, aliases, levels."""

from __future__ import annotations

from typing import TYPE_CHECKING

from nlap_local.core.registry import LazyRegistry
from nlap_local.tasks.pools import check_level

if TYPE_CHECKING:
    from nlap_local.tasks.base import Task

_P = "nlap_local.tasks."
# Spec order: a task's number is its place here.
_TABLE = {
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
}
TASKS = LazyRegistry("task", _TABLE, aliases={
    # VIMA-Bench's file/legacy names and the paper's spellings
    "same_color": "same_texture",
    "same_profile": "same_shape",
    "simple_manipulation": "visual_manipulation",
    "manipulate_old_neighbour": "manipulate_old_neighbor",
    **{f"task{n:02d}": t for n, t in enumerate(_TABLE, start=1)},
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


def tasks_at(level: str) -> tuple[str, ...]:
    """The registered tasks evaluated at `level`, in registry order (their classes say; no PyBullet)."""
    check_level(None, level)
    return tuple(t for t in TASKS if level in TASKS.load(t).levels)
