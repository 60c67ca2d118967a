"""The task commands: one JSON document on stdout, pictures on disk, friendly errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True)


def test_tasks_json_lists_17_with_levels_and_primitives() -> None:
    out = nlap("tasks", "--json")
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)["tasks"]
    assert [r["number"] for r in rows] == list(range(1, 18))
    sweep = {r["task"]: r for r in rows}["sweep_without_touching"]
    assert sweep["primitive"] == "sweep" and sweep["levels"] == ["L4"] and sweep["step_budget"] == 16


def test_oracle_json_reports_per_task_success() -> None:
    out = nlap("oracle", "--tasks", "visual_manipulation,twist", "--level", "L2", "--episodes", "2", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert [(r["task"], r["level"], r["episodes"]) for r in doc["results"]] == [
        ("visual_manipulation", "L2", 2), ("twist", "L2", 2)]
    assert all(r["successes"] == 2 for r in doc["results"])


def test_oracle_rejects_a_task_at_a_level_it_lacks() -> None:
    out = nlap("oracle", "--tasks", "follow_motion", "--level", "L1", "--episodes", "1")
    assert out.returncode != 0 and "L4" in out.stderr and "Traceback" not in out.stderr
    out = nlap("oracle", "--tasks", "rotat", "--episodes", "1")
    assert out.returncode != 0 and "rotate" in out.stderr


def test_show_writes_the_prompt_picture_and_views(tmp_path: Path) -> None:
    out = nlap("show", "--task", "follow_order", "--seed", "2", "--out", str(tmp_path), "--json")
    assert out.returncode == 0, out.stderr
    files = {Path(p).name for p in json.loads(out.stdout)["files"]}
    assert {"prompt.png", "prompt_top.png", "front.png", "top.png", "spec.json"} <= files
    from PIL import Image

    with Image.open(tmp_path / "prompt.png") as picture:
        assert picture.width >= 512 and picture.height > 128
    spec = json.loads((tmp_path / "spec.json").read_text())
    assert spec["task"] == "follow_order" and spec["seed"] == 2
