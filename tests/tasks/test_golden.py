"""Golden episodes: every task's sampled episodes stay as recorded unless its version is bumped.

The file is written only by `make golden` (never by a test); after a deliberate change of a generator,
bump the task's `version`, run `make golden` and review `git diff fixtures/tasks/`.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

from nlap_local.tasks.golden import GOLDEN_SEEDS, golden, problems

GOLDEN = Path(__file__).resolve().parents[2] / "fixtures" / "tasks" / "golden_episodes.json"


def test_every_task_episode_matches_the_golden_file_at_its_version() -> None:
    found = problems(json.loads(GOLDEN.read_text(encoding="utf-8")), golden())
    assert not found, "\n".join(found)


def test_the_golden_file_covers_whole_episodes() -> None:
    stored = json.loads(GOLDEN.read_text(encoding="utf-8"))
    episode = stored["novel_adj"]["episodes"][f"L1/seed{GOLDEN_SEEDS[0]}"]
    assert {"objects", "prompt", "goals", "distractors", "params", "step_budget"} <= set(episode)
    obj = episode["objects"][0]
    assert {"pose", "size", "scale", "fixed", "texture"} <= set(obj) and "yaw" in obj["pose"]
    goal = episode["goals"][0]
    assert goal["targets"] and "eps" in goal


def test_a_changed_episode_needs_a_version_bump_and_a_bump_needs_make_golden() -> None:
    stored = {"rotate": {"version": 1, "episodes": {"L1/seed0": {"params": [["angle", 30]]}}}}
    moved = copy.deepcopy(stored)
    moved["rotate"]["episodes"]["L1/seed0"]["params"] = [["angle", 60]]
    assert problems(stored, copy.deepcopy(stored)) == []
    [same_version] = problems(stored, moved)
    assert "L1/seed0 changed but its version is still 1: bump" in same_version
    moved["rotate"]["version"] = 2
    [bumped] = problems(stored, moved)
    assert "version 1 -> 2: run `make golden`" in bumped
    assert "not in the golden file" in problems({}, stored)[0]
    assert "not a task any more" in problems(stored, {})[0]
