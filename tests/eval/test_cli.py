"""The eval commands from a shell: help, TOML + flag overrides, one JSON document, short errors."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=180)


def test_help_of_every_eval_command() -> None:
    for command in ("eval", "report", "compare"):
        done = nlap(command, "--help")
        assert done.returncode == 0 and "--json" in done.stdout, command


def test_toml_with_flag_overrides_runs_and_prints_one_json_document(tmp_path: Path) -> None:
    sweep = tmp_path / "tiny.toml"
    sweep.write_text('name = "tiny"\ntasks = ["rotate", "follow_motion"]\nepisodes = 5\n'
                     'models = ["smollm2-135m-instruct-q4_1"]\n', encoding="utf-8")
    out = tmp_path / "run"
    done = nlap("eval", "--config", str(sweep), "--episodes", "2", "--model", "oracle", "--model", "random",
                "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)  # exactly one document: progress went to stderr
    assert summary["episodes"] == summary["ran"] == 8 and summary["skipped"] == 0
    assert [t["title"] for t in summary["tables"]][:2] == ["Placement generalization (L1)",
                                                          "Novel task generalization (L4)"]
    saved = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert saved["models"] == ["oracle", "random"] and saved["episodes"] == 2 and saved["name"] == "tiny"
    assert (out / "report.md").is_file() and (out / "results.csv").is_file()
    again = nlap("eval", "--resume", str(out), "--json", "--no-report")
    assert json.loads(again.stdout)["skipped"] == 8


def test_unknown_names_are_short_errors_with_suggestions(tmp_path: Path) -> None:
    done = nlap("eval", "--tasks", "rotat", "--model", "oracle", "--out", str(tmp_path / "x"))
    assert done.returncode == 2 and "Did you mean 'rotate'" in done.stderr and "Traceback" not in done.stderr
    done = nlap("eval", "--model", "orcle", "--out", str(tmp_path / "x"))
    assert done.returncode == 2 and "'oracle'" in done.stderr
    done = nlap("eval", "--level", "L5", "--model", "oracle", "--out", str(tmp_path / "x"))
    assert done.returncode == 2 and "L5" in done.stderr


def test_eval_counts_prompt_tokens_of_its_own_cells_only(tmp_path: Path) -> None:
    from nlap_local.cli.eval import _costs
    from nlap_local.eval.sweep import SweepConfig

    def record(model: str, condition: str, prompt: int, reused: int) -> str:
        cell = {"task": "rotate", "level": "L1", "seed": 10, "model": model, "condition": condition,
                "describer": "ground_truth", "prompt_tokens": prompt, "prompt_tokens_reused": reused}
        return json.dumps(cell) + "\n"

    # a folder that holds another model's and another condition's cells, as runs/modes does
    (tmp_path / "records.jsonl").write_text(
        record("qwen2.5-coder-0.5b-instruct-q4_k_m", "cot", 1000, 400)
        + record("qwen2.5-coder-0.5b-instruct-q4_k_m", "cot+closed", 5000, 4000)
        + record("qwen2.5-coder-1.5b-instruct-q4_k_m", "cot", 2000, 500)
        + record("oracle", "cot", 0, 0), encoding="utf-8")
    sweep = SweepConfig(tasks=("rotate",), episodes=1, first_seed=10,
                        models=("qwen2.5-coder-0.5b-instruct-q4_k_m", "oracle"), conditions=("cot",))
    costs = _costs(tmp_path, sweep)
    assert (costs["prompt_tokens"], costs["prompt_tokens_evaluated"]) == (1000, 600)
    both = replace(sweep, conditions=("cot", "cot+closed"))
    assert _costs(tmp_path, both)["prompt_tokens_evaluated"] == 600 + 1000
