"""`nlap describe` as a user runs it: the planner's text on stdout, one JSON document, short errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

FOLDER = Path(__file__).resolve().parents[2] / "fixtures" / "descriptions"


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=120,
                          check=False)


def test_prints_exactly_the_golden_text() -> None:
    out = nlap("describe", "--task", "1", "--seed", "1")
    assert out.returncode == 0, out.stderr
    assert out.stdout == (FOLDER / "visual_manipulation-L1-seed1.txt").read_text(encoding="utf-8")


def test_json_is_one_document_with_the_text_and_the_hidden_maps() -> None:
    out = nlap("describe", "--task", "twist", "--describer", "noisy", "-o", "p_drop=0.5", "-o", "sigma=16",
               "--noise-seed", "4", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert (doc["task"], doc["level"], doc["seed"], doc["describer"]) == ("twist", "L1", 0, "noisy")
    scene = doc["description"]["environment"]
    assert sorted(doc["hidden"]["id_to_segm"]) == sorted(str(o["id"]) for o in scene)
    assert doc["text"].endswith("\n".join(json.dumps(o, separators=(", ", ": ")) for o in scene))
    again = nlap("describe", "--task", "twist", "--describer", "noisy", "-o", "p_drop=0.5", "-o", "sigma=16",
                 "--noise-seed", "4", "--json")
    assert json.loads(again.stdout) == doc


@pytest.mark.parametrize("args, hint", [
    (["--task", "rotat"], "Did you mean 'rotate'"),
    (["--task", "1", "--describer", "nosy"], "Did you mean 'noisy'"),
    (["--task", "1", "--describer", "noisy", "-o", "sigm=3"], "Did you mean 'sigma'"),
    (["--task", "1", "--describer", "noisy", "-o", "p_drop=2"], "[0, 1]"),
    (["--task", "follow_motion", "--level", "L1"], "L4"),
])
def test_errors_are_one_paragraph_with_a_suggestion(args: list[str], hint: str) -> None:
    out = nlap("describe", *args)
    assert out.returncode == 2 and out.stdout == ""
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and hint in errors[0] and "Traceback" not in out.stderr


def test_help() -> None:
    out = nlap("describe", "--help")
    assert out.returncode == 0 and "--describer" in out.stdout and "--json" in out.stdout
