"""The kit's episodes split along the agent/benchmark line: the view shows pictures and acts, and reaches no label."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from nlap_local.env.actions import Action, PlanarPose, StepResult
from nlap_local.env.privileged import ObjectLabel
from nlap_local.env.view import ROLES, VIEWS, CameraImage, PromptPicture, PromptView, TaskFacts
from nlap_local.eval.benches import get_bench
from nlap_local.perception import describe
from nlap_local.perception.base import DescriberError

# Everything a view's public surface may lead to: the env layer's plain data, and numbers, text and pixels.
PLAIN = (str, int, float, bool, type(None), np.ndarray, np.generic)
SAFE = (CameraImage, PromptPicture, PromptView, TaskFacts, StepResult, tuple, list, dict)


def reachable(root: Any, depth: int = 6) -> list[tuple[str, Any]]:
    """(path, value) of everything reachable from `root` through public attributes, properties, mappings and
    sequences (names starting with "_" are the object's own business, as Python has it)."""
    found: list[tuple[str, Any]] = []
    seen: set[int] = set()

    def walk(value: Any, path: str, left: int) -> None:
        if id(value) in seen or left < 0:
            return
        seen.add(id(value))
        found.append((path, value))
        if isinstance(value, PLAIN):
            return
        if isinstance(value, dict):
            for key, item in value.items():
                walk(item, f"{path}[{key!r}]", left - 1)
            return
        if isinstance(value, list | tuple):
            for i, item in enumerate(value):
                walk(item, f"{path}[{i}]", left - 1)
            return
        for name in dir(value):
            if name.startswith("_"):
                continue
            attribute = getattr(value, name)
            if not callable(attribute):
                walk(attribute, f"{path}.{name}", left - 1)

    walk(root, "view", depth)
    return found


@pytest.mark.parametrize("task", ["visual_manipulation", "twist", "follow_order", "sweep_without_exceeding",
                                  "novel_adj"])
def test_the_view_reaches_no_label_no_spec_and_no_pose(task: str) -> None:
    kit = get_bench("kit")
    with kit.open(task, kit.levels(task)[0], 3) as opened:
        view = opened.view
        labels = opened.privileged.scene_labels()  # type: ignore[union-attr]
        # the placeholder names are the prompt's own words ({bounds}); any other object key would be a leak
        keys = {label.key for label in labels.values()} - {p.name for p in view.prompt.pictures}
        found = reachable(view)
        assert any(isinstance(value, CameraImage) for _, value in found)  # the walk did reach the pictures
        for path, value in found:
            assert isinstance(value, PLAIN + SAFE) or path == "view", f"{path} is a {type(value).__name__}"
            assert not isinstance(value, ObjectLabel | PlanarPose)
            assert not (isinstance(value, str) and value in keys), f"{path} names the object key {value!r}"
        observed = view.observe()
        assert set(observed) == set(VIEWS) and not view.steps_taken
        assert [p.role for p in view.prompt.pictures] and {p.role for p in view.prompt.pictures} <= set(ROLES)


def test_a_describer_handed_the_view_alone_reads_no_label() -> None:
    kit = get_bench("kit")
    with kit.open("visual_manipulation", "L1", 0) as opened:
        with pytest.raises(DescriberError, match="labels"):
            describe(opened.view, "ground_truth")
        with pytest.raises(DescriberError, match="labels"):
            describe(opened.view, "noisy", p_shape=0.5)  # noise on top of ground truth needs it just as much
        described = describe(opened.view, "ground_truth", privileged=opened.privileged)
        assert described.environment.objects and described.id_to_key


def test_the_view_acts_and_the_privileged_side_sees_the_move() -> None:
    kit = get_bench("kit")
    with kit.open("visual_manipulation", "L1", 0) as opened:
        view, privileged = opened.view, opened.privileged
        assert privileged is not None
        run = privileged.oracle_run()
        assert run.success and len(run.actions) == 1
        before = privileged.poses()
        result = view.step(run.actions[0].action)
        assert result.success and view.steps_taken == 1 and view.steps_left == view.facts.step_budget - 1
        moved = [key for key, pose in privileged.poses().items() if pose != before[key]]
        assert privileged.key_of(run.actions[0].target) in moved
        assert isinstance(run.actions[0].action, Action)
