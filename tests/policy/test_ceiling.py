"""The perfect-text ceiling in CI: the oracle's plan as model JSON, through the full planner path, succeeds."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from nlap_local.eval.ceiling import run_row
from nlap_local.eval.rollout import run_episode
from nlap_local.policy.nlap import PlannerConfig
from nlap_local.tasks import TASK_IDS, get_task

SEEDS = (0, 1, 2)


@pytest.mark.parametrize("task", TASK_IDS)
def test_perfect_text_solves_every_task(task: str) -> None:
    row = run_row(task, get_task(task).levels[0], SEEDS, PlannerConfig(condition="cot"))
    assert row.successes == row.episodes, row.reasons


@pytest.mark.parametrize("task", ["rearrange_then_restore", "sweep_without_exceeding", "twist"])
def test_perfect_text_in_prefix_mode(task: str) -> None:
    run = run_episode(task, None, 3, None, PlannerConfig(condition="no_cot", reasoning_mode="prefix"))
    assert run.result.completion.validation_error is None  # the scripted text met the strict constraint
    assert run.result.plan.reasoning and run.outcome.success


def test_the_scripted_reply_went_through_the_strict_constraint() -> None:
    run = run_episode("rotate", None, 0, None, PlannerConfig(condition="zero_shot"))
    assert run.result.completion.parsed is not None and run.result.completion.backend == "scripted"
    assert run.outcome.success and run.oracle_success


def test_the_ceiling_module_prints_one_json_document() -> None:
    out = subprocess.run([sys.executable, "-m", "nlap_local.eval.ceiling", "--tasks", "visual_manipulation",
                          "--seeds", "2", "--json"], capture_output=True, text=True, check=True, timeout=300)
    rows = json.loads(out.stdout)["rows"]
    assert rows[0]["task"] == "visual_manipulation" and rows[0]["successes"] == 2
