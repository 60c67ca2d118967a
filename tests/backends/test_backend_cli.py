"""`nlap generate` and `nlap bench backends` from the command line, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from nlap_local.backends.catalog import ModelEntry
from nlap_local.benchmarks.backends import plan_schema

from .backend_helpers import require_module


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, check=False)


def test_help_texts() -> None:
    for command in (["generate", "--help"], ["bench", "backends", "--help"]):
        done = nlap(*command)
        assert done.returncode == 0 and "Usage:" in done.stdout


def test_generate_under_a_schema_prints_one_json_document(default_model: ModelEntry, tmp_path: Path) -> None:
    require_module("llama_cpp")
    schema = tmp_path / "plan.json"
    schema.write_text(json.dumps(plan_schema([3, 5], max_actions=1)))
    done = nlap("generate", "--schema", str(schema), "--max-tokens", "120", "--json",
                "Objects: id 3 red block at (400, 300); id 5 bowl at (900, 500). Put the block in the bowl.")
    assert done.returncode == 0, done.stderr
    completion = json.loads(done.stdout)
    assert completion["validation_error"] is None
    assert completion["parsed"]["value"]["actions"][0]["target_object_id"] in (3, 5)


def test_a_bad_schema_file_is_a_one_paragraph_error(tmp_path: Path) -> None:
    schema = tmp_path / "bad.json"
    schema.write_text('{"type": "intger"}')
    done = nlap("generate", "--schema", str(schema), "hello")
    assert done.returncode == 2
    assert done.stderr.startswith("error: ") and "not a valid JSON Schema" in done.stderr
    assert "Traceback" not in done.stderr


def test_bench_backends_times_free_constrained_and_step_by_step_decoding(default_model: ModelEntry) -> None:
    require_module("llama_cpp")
    entry = default_model
    done = nlap("bench", "backends", "--model", entry.id, "--backend", "llama_cpp", "--tokens", "24", "--repeats", "1",
                "--json")
    assert done.returncode == 0, done.stderr
    (row,) = json.loads(done.stdout)["results"]
    assert "error" not in row, row
    assert row["constrained_valid"] and row["constrained_tokens"] > 1
    assert min(row["decode_free_tok_s"], row["decode_constrained_tok_s"], row["decode_constrained_stepwise_tok_s"]) > 0
    # the ratio is of the unrounded speeds, each printed to 0.1 tok/s: it lies within what those roundings allow
    stepwise, free = row["decode_constrained_stepwise_tok_s"], row["decode_free_tok_s"]
    assert (stepwise - 0.05) / (free + 0.05) - 0.0005 <= row["stepwise_ratio"] <= (stepwise + 0.05) / (free - 0.05) + 0.0005
    assert 0 < row["reuse_saved_tokens"] < row["reuse_prompt_tokens"]
