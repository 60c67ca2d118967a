"""`nlap episode`: prompt, raw output, actions and outcome for people; one JSON document; a transcript and GIF."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=300)


def test_episode_prints_prompt_output_actions_and_outcome() -> None:
    out = nlap("episode", "--task", "rotate", "--seed", "1", "--model", "perfect_text", "--condition", "cot")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    for part in ("=== SYSTEM ===", "EXAMPLE", "INPUT", "=== RAW OUTPUT ===", "actions", "outcome: SUCCESS", "tokens:"):
        assert part in text


def test_episode_json_and_save_write_a_transcript_and_a_gif(tmp_path: Path) -> None:
    out = nlap("episode", "--task", "rearrange_then_restore", "--model", "perfect-text", "--condition", "no_cot",
               "--save", str(tmp_path), "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["outcome"]["success"] and doc["plan"]["example_task"] == "rearrange_then_restore"
    assert len(doc["outcome"]["steps"]) == len(doc["plan"]["actions"]) >= 2
    saved = json.loads((tmp_path / "rearrange_then_restore-L1-seed0.json").read_text())
    assert saved["provenance"]["condition"] == "no_cot" and saved["prompt"]["user"].endswith("OUTPUT:")
    gif = tmp_path / "rearrange_then_restore-L1-seed0.gif"
    assert gif.read_bytes()[:6] == b"GIF89a"
    from PIL import Image

    with Image.open(gif) as image:  # the top view before, then after each action
        assert image.n_frames == len(doc["outcome"]["steps"]) + 1


def test_episode_names_suggest_the_closest() -> None:
    out = nlap("episode", "--task", "rotat", "--model", "perfect_text")
    assert out.returncode == 2 and "rotate" in out.stderr and "Traceback" not in out.stderr
    out = nlap("episode", "--task", "rotate", "--model", "perfect_text", "--condition", "nocot")
    assert out.returncode == 2 and "no_cot" in out.stderr
    out = nlap("episode", "--task", "rotate", "--model", "smollm2")
    assert out.returncode == 2 and "smollm2-135m-instruct-q4_1" in out.stderr


def test_episode_help() -> None:
    out = nlap("episode", "--help")
    assert out.returncode == 0 and "--condition" in out.stdout and "perfect-text" in out.stdout
