"""The task table: 17 ids in spec order, one module per id, aliases, suggestions, light imports."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.core.errors import UnknownNameError
from nlap_local.tasks import NUMBERS, TASK_IDS, TASKS, canonical, get_task

SPEC_ORDER = ["visual_manipulation", "scene_understanding", "rotate", "rearrange", "rearrange_then_restore",
              "novel_adj", "novel_noun", "novel_adj_and_noun", "twist", "follow_motion", "follow_order",
              "sweep_without_exceeding", "sweep_without_touching", "same_texture", "same_shape",
              "manipulate_old_neighbor", "pick_in_order_then_restore"]
SWEEPS = {"sweep_without_exceeding", "sweep_without_touching"}


def test_exactly_the_17_tasks_in_spec_order() -> None:
    assert list(TASK_IDS) == SPEC_ORDER
    assert [NUMBERS[t] for t in SPEC_ORDER] == list(range(1, 18))
    assert [canonical(f"task{n:02d}") for n in range(1, 18)] == SPEC_ORDER


@pytest.mark.parametrize("task_id", SPEC_ORDER)
def test_module_is_named_after_the_task_and_class_id_matches(task_id: str) -> None:
    module_name, _, cls_name = TASKS[task_id].partition(":")
    assert module_name == f"nlap_local.tasks.{task_id}"
    cls = getattr(importlib.import_module(module_name), cls_name)
    assert cls.id == task_id
    assert Path(sys.modules[module_name].__file__ or "").stem == task_id
    task = get_task(task_id)
    assert task.number == NUMBERS[task_id]
    assert task.primitive == ("sweep" if task_id in SWEEPS else "pick_and_place")
    assert task.step_budget == task.oracle_max_steps + 2
    for part in ("Description:", "Randomizations:", "Success conditions:", "Prompt:"):
        assert part in (cls.__doc__ or ""), f"{cls_name} docstring lacks {part}"


def test_budgets_match_the_spec() -> None:
    budgets = {"visual_manipulation": 3, "scene_understanding": 3, "rotate": 3, "rearrange": 5,
               "rearrange_then_restore": 8, "novel_adj": 3, "novel_noun": 3, "novel_adj_and_noun": 3, "twist": 5,
               "follow_motion": 4, "follow_order": 4, "sweep_without_exceeding": 8, "sweep_without_touching": 14,
               "same_texture": 4, "same_shape": 4, "manipulate_old_neighbor": 4, "pick_in_order_then_restore": 4}
    assert {t: get_task(t).oracle_max_steps for t in TASK_IDS} == budgets


@pytest.mark.parametrize(("name", "expected"), [
    ("same_color", "same_texture"), ("task03", "rotate"), ("3", "rotate"), ("17", "pick_in_order_then_restore"),
    ("require_reasoning/same_shape", "same_shape"), ("rotate", "rotate")])
def test_aliases_numbers_and_group_prefixes(name: str, expected: str) -> None:
    assert canonical(name) == expected


def test_unknown_name_suggests_the_closest() -> None:
    with pytest.raises(UnknownNameError) as err:
        get_task("rearange")
    assert "rearrange" in str(err.value)


def test_importing_tasks_and_all_classes_does_not_load_pybullet() -> None:
    code = ("import sys, json; import nlap_local.tasks as t, nlap_local.tasks.spec, nlap_local.tasks.pools; "
            "[t.get_task(i).sample(0, t.get_task(i).levels[0]) for i in t.TASK_IDS]; t.tasks_at('L4'); "
            "print(json.dumps('pybullet' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) is False
