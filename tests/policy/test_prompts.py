"""Prompt data: every condition x task renders, the ablation really drops the reasoning, templates are strict."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError, UnknownNameError
from nlap_local.policy.nlap import Planner, PlannerConfig
from nlap_local.policy.prompts import (
    condition_names,
    example_for,
    example_tasks,
    load_condition,
    load_example,
    load_template,
    prompts_dir,
)
from nlap_local.tasks import TASK_IDS, get_task
from tests.policy.helpers import load_fixture

CONDITIONS = ("cot", "no_cot", "zero_shot")


def planner(condition: str, **options: object) -> Planner:
    return Planner(ScriptedBackend(["unused"]), PlannerConfig(condition=condition, **options))  # type: ignore[arg-type]


def test_the_three_conditions_exist() -> None:
    assert set(CONDITIONS) <= set(condition_names())


@pytest.mark.parametrize("mode", ["field", "prefix"])
@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("task", TASK_IDS)
def test_every_condition_renders_every_task(task: str, condition: str, mode: str) -> None:
    description, budget = load_fixture(task)
    prompt = planner(condition, reasoning_mode=mode).render(description, get_task(task).facts)
    text = prompt.system + prompt.user
    assert "{{" not in text and "{%" not in text and "Undefined" not in text
    assert prompt.user.rstrip().endswith("OUTPUT:")
    assert description.to_text() in prompt.user
    assert ("EXAMPLE" in prompt.user) == (condition != "zero_shot")
    if condition != "zero_shot":
        assert prompt.example_task == get_task(task).facts.example_task
    schema = prompt.constraint.schema
    items = schema["properties"]["actions"]["items"]["properties"]
    assert items["target_object_id"]["enum"] == list(description.scene_ids)
    assert schema["properties"]["actions"]["maxItems"] == budget


def example_outputs(condition: str, mode: str = "field") -> str:
    description, _budget = load_fixture("visual_manipulation")
    user = planner(condition, reasoning_mode=mode).render(description, get_task("visual_manipulation").facts).user
    return user.split("OUTPUT:\n", 1)[1].split("\n\nINPUT", 1)[0]


def test_cot_example_carries_its_hand_written_reasoning_and_no_cot_none() -> None:
    steps = load_example("visual_manipulation").reasoning
    cot = json.loads(example_outputs("cot"))
    no_cot = json.loads(example_outputs("no_cot"))
    assert cot["reasoning"] == list(steps) and list(cot) == ["reasoning", "actions"]
    assert list(no_cot) == ["actions"] and no_cot["actions"] == cot["actions"]
    for step in steps:
        assert step not in example_outputs("no_cot") and step not in example_outputs("no_cot", "prefix")
    assert steps[0] in example_outputs("cot", "prefix")


def test_no_cot_still_asks_for_reasoning_first() -> None:
    description, _budget = load_fixture("rotate")
    prompt = planner("no_cot").render(description, get_task("rotate").facts)
    assert prompt.constraint.schema["required"][0] == "reasoning"
    assert "reasoning" in prompt.system and "first" in prompt.system
    prefix = planner("no_cot", reasoning_mode="prefix").render(description, get_task("rotate").facts)
    assert prefix.constraint.reasoning is not None


def test_every_task_has_an_example_with_reasoning() -> None:
    assert example_tasks() == sorted(TASK_IDS)
    for task in TASK_IDS:
        example = load_example(task)
        assert example.task == task and len(example.reasoning) >= 3 and example.actions


def test_example_choice_follows_the_paper_and_can_be_overridden() -> None:
    facts = {t: get_task(t).facts for t in ("follow_motion", "sweep_without_touching", "same_texture", "rotate")}
    assert example_for(facts["follow_motion"]) == "rearrange_then_restore"
    assert example_for(facts["sweep_without_touching"]) == "sweep_without_exceeding"
    assert example_for(facts["same_texture"]) == "same_shape"
    assert example_for(facts["rotate"]) == "rotate"
    assert example_for(facts["follow_motion"], "same_task") == "follow_motion"
    assert example_for(facts["rotate"], "visual_manipulation") == "visual_manipulation"  # ids: the CLI canonicalizes
    description, _budget = load_fixture("follow_motion")
    own = planner("cot", example="same_task").render(description, get_task("follow_motion").facts)
    assert own.example_task == "follow_motion"


def test_unknown_condition_suggests_the_closest() -> None:
    with pytest.raises(UnknownNameError, match="no_cot"):
        load_condition("no-cot")


def copy_prompts(tmp_path: Path) -> Path:
    root = tmp_path / "prompts"
    shutil.copytree(prompts_dir(), root)
    return root


def test_a_template_using_an_undeclared_variable_is_refused(tmp_path: Path) -> None:
    root = copy_prompts(tmp_path)
    episode = root / "episode.j2"
    episode.write_text(episode.read_text() + "{{ mystery }}\n")
    with pytest.raises(ConfigError, match="mystery"):
        load_template("episode", root)


def test_rendering_without_a_declared_variable_is_an_error() -> None:
    template = load_template("episode")
    with pytest.raises(ConfigError, match="missing"):
        template.render({"example": None, "episode": "x", "reasoning_mode": "field"})


def test_a_condition_with_a_bad_field_names_file_and_line(tmp_path: Path) -> None:
    root = copy_prompts(tmp_path)
    (root / "conditions" / "odd.toml").write_text('description = "x"\nexample = "sometimes"\n')
    with pytest.raises(ConfigError, match=re.escape("odd.toml:2")):
        load_condition("odd", root)
