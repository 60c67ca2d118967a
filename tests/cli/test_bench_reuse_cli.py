"""`nlap bench reuse` end to end on tiny sweeps: its numbers agree with each other, the table and the library."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from nlap_local.backends.catalog import DEFAULT_MODEL, ModelEntry
from nlap_local.eval.sweep import cells, load_sweep

# rearrange_then_restore and follow_motion show the same example: their prompts share a long prefix
SHARED = 'tasks = ["rearrange_then_restore", "follow_motion"]\nepisodes = 2\n'
SINGLE = 'tasks = ["visual_manipulation"]\nepisodes = 1\nconditions = ["zero_shot"]\n'


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    # the plain rich table, whatever the caller's environment asks for
    env = {k: v for k, v in os.environ.items() if k not in ("FORCE_COLOR", "NLAP_TABLE_FORMAT")}
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True,
                          env={**env, "NLAP_DEBUG": ""}, timeout=600, check=False)


@pytest.fixture
def sweeps(tmp_path: Path) -> tuple[Path, Path]:
    shared, single = tmp_path / "shared.toml", tmp_path / "single.toml"
    shared.write_text(SHARED)
    single.write_text(SINGLE)
    return shared, single


@pytest.fixture(scope="module")
def tokenizer(default_model: ModelEntry) -> Iterator[Any]:
    from nlap_local.backends.llamacpp import LlamaTokenizer

    loaded = LlamaTokenizer.from_entry(default_model)
    yield loaded
    loaded.close()


@pytest.mark.network
@pytest.mark.slow
def test_bench_reuse_counts_are_consistent_and_match_the_library(sweeps: tuple[Path, Path], tokenizer: Any) -> None:
    from nlap_local.benchmarks.reuse import condition_major, floor, in_order, sweep_prompts

    shared, single = sweeps
    done = nlap("bench", "reuse", "--config", str(shared), "--config", str(single), "--json")
    assert done.returncode == 0, done.stderr
    document = json.loads(done.stdout)
    assert document["model"] == DEFAULT_MODEL and document["target"] == pytest.approx(1 / 3)
    assert [r["sweep"] for r in document["results"]] == ["shared.toml", "single.toml"]
    assert "bench reuse: shared.toml" in done.stderr  # progress goes to stderr, never into the JSON
    for path, row in zip(sweeps, document["results"], strict=True):
        config = load_sweep(path)
        assert row["episodes"] == len([c for c in cells(config) if c.model == DEFAULT_MODEL])
        assert 0 < row["floor"] <= row["evaluated"] <= row["prompt_tokens"]
        assert row["ratio"] == round(row["evaluated"] / row["prompt_tokens"], 4)
        assert row["floor_ratio"] == round(row["floor"] / row["prompt_tokens"], 4)
        prompts = sweep_prompts(config, DEFAULT_MODEL, tokenizer.tokenize_prompt)
        earlier = sweep_prompts(config, DEFAULT_MODEL, tokenizer.tokenize_prompt, order=condition_major)
        assert (row["prompt_tokens"], row["evaluated"]) == (in_order(prompts).total, in_order(prompts).evaluated)
        assert row["floor"] == floor(prompts).evaluated
        assert row["condition_major_ratio"] == round(in_order(earlier).ratio, 4)
    reused, alone = document["results"]
    assert reused["evaluated"] < reused["prompt_tokens"]  # the shared example block is evaluated once
    assert alone["episodes"] == 1 and alone["floor"] == alone["evaluated"] == alone["prompt_tokens"]


@pytest.mark.network
@pytest.mark.slow
def test_bench_reuse_table_shows_the_same_numbers(sweeps: tuple[Path, Path], default_model: ModelEntry) -> None:
    shared, _ = sweeps
    table = nlap("bench", "reuse", "--config", str(shared))
    assert table.returncode == 0, table.stderr
    as_json = nlap("bench", "reuse", "--config", str(shared), "--json")
    row = json.loads(as_json.stdout)["results"][0]
    line = next(line for line in table.stdout.splitlines() if "shared.toml" in line)
    cells_shown = [c.strip() for c in line.strip("│┃| ").split("│")]
    assert cells_shown == ["shared.toml", str(row["episodes"]), str(row["prompt_tokens"]), str(row["evaluated"]),
                           f"{row['ratio']:.3f}", f"{row['floor_ratio']:.3f}", f"{row['condition_major_ratio']:.3f}"]
    assert "bench reuse: shared.toml" in table.stderr and "bench reuse: shared.toml" not in table.stdout


def test_bench_reuse_of_a_model_that_is_not_pulled_says_how_to_pull_it(sweeps: tuple[Path, Path],
                                                                        nlap_home: Path) -> None:
    done = nlap("bench", "reuse", "--config", str(sweeps[0]), "--json")
    assert done.returncode == 1 and done.stdout == ""
    assert f"Fetch it with: nlap models pull {DEFAULT_MODEL}" in done.stderr and "Traceback" not in done.stderr


def test_bench_reuse_of_an_unknown_model_suggests_the_closest(sweeps: tuple[Path, Path]) -> None:
    done = nlap("bench", "reuse", "--model", "smolm2", "--config", str(sweeps[0]))
    assert done.returncode == 2 and done.stdout == ""
    assert f"Did you mean '{DEFAULT_MODEL}'" in done.stderr


def test_bench_reuse_of_a_malformed_sweep_names_file_and_line(tmp_path: Path, nlap_home: Path) -> None:
    # the sweep is read before any model file is opened: an empty cache still gets the config error
    bad = tmp_path / "bad.toml"
    bad.write_text('tasks = ["rotate"]\nepisdoes = 2\n')
    done = nlap("bench", "reuse", "--config", str(bad))
    assert done.returncode == 2, done.stderr
    assert f"{bad}:2:" in done.stderr and "'episodes'" in done.stderr
