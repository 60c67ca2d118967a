"""Levels and partitions (spec 3.5 and 6): which tasks exist where, and what each level draws from."""

from __future__ import annotations

import pytest

from nlap_local.core.errors import UnknownNameError
from nlap_local.sim.vocab import SHAPES, TEXTURES
from nlap_local.tasks import get_task, tasks_at
from nlap_local.tasks import pools as P
from nlap_local.tasks.pools import LEVEL_NAMES, check_level

ALL_PAIRS = [(t, lv) for lv in LEVEL_NAMES for t in tasks_at(lv)]


def test_level_membership() -> None:
    assert len(tasks_at("L1")) == len(tasks_at("L2")) == 13
    assert len(tasks_at("L3")) == 12 and "sweep_without_exceeding" not in tasks_at("L3")
    assert set(tasks_at("L4")) == {"sweep_without_touching", "novel_adj_and_noun", "follow_motion", "same_texture"}
    assert len(ALL_PAIRS) == 42


def test_a_level_a_task_lacks_and_an_unknown_level_are_refused() -> None:
    with pytest.raises(UnknownNameError, match="is not part of level L1; it exists at L4"):
        get_task("follow_motion").pools("L1")
    with pytest.raises(UnknownNameError, match="it exists at L1, L2, L3"):
        check_level("rotate", "L4", get_task("rotate").levels)
    with pytest.raises(UnknownNameError, match="Known: L1, L2, L3, L4"):
        tasks_at("L5")


def test_pool_sizes_and_names() -> None:
    assert len(P.FIRST_HALF) == 24 and len(P.SECOND_HALF) == 25 and P.FIRST_HALF[0] == "brick"
    assert (len(P.DRAGGED_OBJ), len(P.COLOR_SET_1), len(P.COLOR_SET_2)) == (14, 19, 20)
    assert (len(P.COLOR_SET_1_WITH_DARK), len(P.COLOR_SUBSET_1_WITH_DARK), len(P.DRAGGED_19)) == (24, 28, 19)
    for name in (*P.COLOR_SET_1, *P.COLOR_SET_2, *P.COLOR_SET_1_WITH_DARK, *P.COLOR_SUBSET_1_WITH_DARK):
        assert name in TEXTURES
    for name in (*P.DRAGGED_19, *P.SAME_PROFILE_19, *P.BASES_6):
        assert name in SHAPES


@pytest.mark.parametrize(("task", "level"), ALL_PAIRS)
def test_episodes_draw_only_from_their_level_pools(task: str, level: str) -> None:
    pools = get_task(task).pools(level)
    shapes = {*pools.dragged_shapes, *pools.base_shapes, "three-sided rectangle", "line"}
    textures = {*pools.dragged_textures, *pools.base_textures, "gray"}
    for seed in range(4):
        spec = get_task(task).sample(seed, level)
        shown = [o for a in spec.prompt.assets for o in a.objects]
        for obj in [*spec.objects, *shown]:
            assert obj.shape in shapes, (obj.key, obj.shape)
            assert obj.texture in textures, (obj.key, obj.texture)


def test_l3_uses_only_novel_shapes_and_l1_none() -> None:
    novel = {*P.NOVEL_DRAGGED, *P.NOVEL_BASES}
    for task in tasks_at("L3"):
        for seed in range(3):
            spec = get_task(task).sample(seed, "L3")
            dragged = [o for o in spec.objects if SHAPES[o.shape].role == "dragged" and o.shape != "shorter block"]
            bases = [o for o in spec.objects if SHAPES[o.shape].role == "base"]
            assert all(o.shape in novel for o in dragged + bases), task
    for task in tasks_at("L1"):
        spec = get_task(task).sample(0, "L1")
        assert not any(o.shape in novel for o in spec.objects), task


def test_l2_swaps_the_colour_sets() -> None:
    assert get_task("visual_manipulation").pools("L2").dragged_textures == P.COLOR_SET_2
    assert get_task("visual_manipulation").pools("L2").base_textures == P.COLOR_SET_1
    assert get_task("novel_adj").pools("L2").dragged_textures == P.COLOR_SUBSET_1_WITH_DARK
    assert get_task("rotate").pools("L3").dragged_shapes == ("letter R",)
    assert get_task("pick_in_order_then_restore").pools("L3").base_shapes == ("pallet",)
