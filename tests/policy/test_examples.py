"""The stored in-context examples: the machine-made half still equals what the generator and describer give."""

from __future__ import annotations

import json

import pytest

from nlap_local.eval.examples import path_of, stale
from nlap_local.policy.prompts import example_tasks, load_example
from nlap_local.tasks import TASK_IDS


@pytest.mark.parametrize("task", TASK_IDS)
def test_stored_example_matches_a_fresh_generation(task: str) -> None:
    assert stale(task) == []


@pytest.mark.parametrize("task", TASK_IDS)
def test_example_reasoning_names_the_ids_its_plan_uses(task: str) -> None:
    example = load_example(task)
    stored = json.loads(path_of(task).read_text())
    assert stored["plan_source"] == "described"  # the plan reads from the described centres
    text = " ".join(example.reasoning)
    for action in example.actions:
        assert f"id {action['target_object_id']}" in text
        assert str(action["to"]["x"]) in text  # the reasoning arrives at the plan's numbers


def test_all_seventeen_examples_exist() -> None:
    assert example_tasks() == sorted(TASK_IDS)


@pytest.mark.parametrize("task", TASK_IDS)
def test_example_reasoning_fits_the_reasoning_field_bounds(task: str) -> None:
    from nlap_local.policy.schema import MAX_REASONING_STEPS, MAX_STEP_CHARS

    steps = load_example(task).reasoning
    assert len(steps) <= MAX_REASONING_STEPS and max(len(s) for s in steps) <= MAX_STEP_CHARS
