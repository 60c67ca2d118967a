"""Adding a task touches only the files docs/tasks.md lists: proven on a throwaway task that gets nothing else."""

from __future__ import annotations

import json
import re
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from nlap_local.eval.describe import GOLDEN_SEEDS as DESCRIPTION_SEEDS
from nlap_local.eval.describe import golden_name, golden_text
from nlap_local.eval.examples import first_solved, stale, write
from nlap_local.policy.cap.planner import load_cap_example
from nlap_local.policy.prompts import load_example
from nlap_local.tasks import TASKS, get_task, tasks_at
from nlap_local.tasks.check import check_task
from nlap_local.tasks.golden import golden, problems
from nlap_local.tasks.golden import write as write_golden
from nlap_local.tasks.version import code_hash

REPO = Path(__file__).resolve().parents[2]
TASK_ID = "put_on_base"
# What the test provides, as docs/tasks.md names it; each one is made below and nothing else is.
PROVIDED = {
    "nlap_local/tasks/<task_id>.py",
    "nlap_local/tasks/__init__.py",
    "prompts/examples/<task_id>/episode.json",
    "prompts/examples/<task_id>/reasoning.txt",
    "prompts/cap/examples/<task_id>/program.py",
    "prompts/cap/examples/<task_id>/reasoning.txt",
    "fixtures/tasks/golden_episodes.json",
    "fixtures/descriptions/<task_id>-<level>-seed<N>.txt",
}
# Levels and pools other than the defaults, so that the test sees them come from the class alone.
MODULE = '''
    """A throwaway task: put the pictured object onto the pictured base."""

    from __future__ import annotations

    from nlap_local.tasks.base import Draw, Task
    from nlap_local.tasks.common import base_and_dragged, into
    from nlap_local.tasks.pools import FIRST_HALF, SECOND_HALF, Pools
    from nlap_local.tasks.prompt import fill, object_image
    from nlap_local.tasks.spec import EpisodeSpec


    class PutOnBase(Task):
        """Put on base.

        Description: put the pictured object onto the pictured base.
        Randomizations: base and dragged shape, texture and pose.
        Success conditions: the dragged object within 0.1 m of the base. Failure: workspace.
        Prompt: "Put the {{dragged_obj}} onto the {{base_obj}}."
        """

        id = "put_on_base"
        number = {number}
        title = "Put on base"
        version = 1
        oracle_max_steps = 2
        template = "Put the {{dragged_obj}} onto the {{base_obj}}."
        levels = ("L1", "L4")
        default_pools = Pools(("letter A", "ring"), ("pallet", "bowl"), FIRST_HALF, SECOND_HALF)
        training_shapes = ("block", "cross")

        def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
            base, dragged = base_and_dragged(draw)
            prompt = fill(self.template, {{}}, [object_image("dragged_obj", dragged), object_image("base_obj", base)])
            return self.episode(draw, seed, prompt, [into("dragged", "base")])
'''
PROGRAM = '''item = match(images["dragged_obj"][0], scene)
base = match(images["base_obj"][0], scene)
pick_place(item.center, base.center)
'''
CAP_REASONING = '''The task is to put the object pictured as dragged_obj onto the object pictured as base_obj.
A picture of one object gives no position, so look for the scene object with the same shape and texture.
One pick_place from the object's center to the base's center does it, with no rotation.
'''


def documented_files() -> set[str]:
    """The files the "Adding a task" section of docs/tasks.md lists, one `path` bullet each."""
    text = (REPO / "docs" / "tasks.md").read_text(encoding="utf-8")
    section = text.split("\n## Adding a task\n", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"^\* `([^`]+)`", section, flags=re.MULTILINE))


def nlap_reasoning(record: dict[str, Any]) -> str:
    """Hand-written in a real task; here it names the ids and numbers of the example's plan, as the suite asks."""
    lines = ["# Reasoning for the put_on_base example.",
             "- The task is to put the object shown as dragged_obj onto the object shown as base_obj."]
    for a in record["actions"]:
        lines.append(f"- Move id {a['target_object_id']} from ({a['from']['x']}, {a['from']['y']}) to the base's "
                     f"centre at x {a['to']['x']}, y {a['to']['y']}.")
    return "\n".join(lines) + "\n"


@pytest.fixture
def throwaway(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The task's module on sys.path, its row in the registry and an empty prompts folder, for this test only."""
    (tmp_path / f"{TASK_ID}.py").write_text(textwrap.dedent(MODULE.format(number=len(TASKS) + 1)), encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("NLAP_PROMPTS_DIR", str(tmp_path / "prompts"))
    with TASKS.registered(TASK_ID, f"{TASK_ID}:PutOnBase"):
        yield tmp_path
    sys.modules.pop(TASK_ID, None)


def test_the_documented_files_are_the_ones_a_new_task_needs() -> None:
    assert documented_files() == PROVIDED


def test_a_task_with_only_the_documented_files_passes_what_the_suite_runs_per_task(throwaway: Path) -> None:
    task = get_task(TASK_ID)
    assert task.levels == ("L1", "L4") and [TASK_ID in tasks_at(lv) for lv in ("L1", "L3", "L4")] == [True, False, True]

    report = check_task(TASK_ID, seeds=(0, 1))
    assert report.ok, "\n".join(f"{r.check} {r.level} seed {r.seed}: {r.detail}" for r in report.failures)
    assert {r.level for r in report.results if r.check == "oracle"} == {"L1", "L4"}
    for level, shapes in (("L1", {"block", "cross"}), ("L4", {"letter A", "ring"})):
        dragged = {o.shape for s in range(4) for o in task.sample(s, level).objects if o.key == "dragged"}
        assert dragged <= shapes and dragged, level
    assert len(code_hash(TASK_ID)) == 12

    # make golden: the committed file lacks only this task; the rewritten one has it at every level
    current = golden()
    committed = json.loads((REPO / "fixtures" / "tasks" / "golden_episodes.json").read_text(encoding="utf-8"))
    assert [p.split(":")[0] for p in problems(committed, current)] == [TASK_ID]
    rewritten = json.loads(write_golden(throwaway / "golden_episodes.json").read_text(encoding="utf-8"))
    assert problems(rewritten, current) == []
    assert set(rewritten[TASK_ID]["episodes"]) == {"L1/seed0", "L1/seed1", "L4/seed0", "L4/seed1"}
    for seed in DESCRIPTION_SEEDS:
        text = golden_text(TASK_ID, task.levels[0], seed)
        (throwaway / golden_name(TASK_ID, task.levels[0], seed)).write_text(text, encoding="utf-8")
        assert "Put the {dragged_obj} onto the {base_obj}." in text

    # the two in-context examples
    prompts = throwaway / "prompts"
    record = first_solved(TASK_ID)
    write(record, prompts).with_name("reasoning.txt").write_text(nlap_reasoning(record), encoding="utf-8")
    cap = prompts / "cap" / "examples" / TASK_ID
    cap.mkdir(parents=True)
    (cap / "program.py").write_text(PROGRAM, encoding="utf-8")
    (cap / "reasoning.txt").write_text(CAP_REASONING, encoding="utf-8")
    example = load_example(TASK_ID)
    assert example.task == TASK_ID and example.actions and stale(TASK_ID) == []
    assert load_cap_example(TASK_ID).program == PROGRAM

