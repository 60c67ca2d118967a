"""`make reproduce` runs the paper's protocol with the model and K that measured best, each a make variable."""

from __future__ import annotations

import itertools
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from nlap_local.eval.sweep import BASELINES, load_sweep

ROOT = Path(__file__).resolve().parent.parent


def eval_command(*variables: str) -> list[str]:
    """The `nlap eval` command `make reproduce` would run, from `make -n` (continued lines joined)."""
    if shutil.which("make") is None:
        pytest.fail("make is not installed: the kit's targets need it")
    done = subprocess.run(["make", "-n", "reproduce", *variables], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, check=True)
    lines = done.stdout.replace("\\\n", " ").splitlines()
    found = [shlex.split(line) for line in lines if " eval " in line]
    assert len(found) == 1, done.stdout
    return found[0]


def flag_values(command: list[str], flag: str) -> list[str]:
    return [value for name, value in itertools.pairwise(command) if name == flag]


def test_make_reproduce_passes_model_and_parallel_through() -> None:
    command = eval_command("MODEL=x", "PARALLEL=4")
    assert command[0].endswith("nlap") and command[1] == "eval"
    assert flag_values(command, "--config") == ["configs/reproduce.toml"]
    assert flag_values(command, "--model") == ["x", "oracle", "perfect-text", "random"]
    assert flag_values(command, "--parallel") == ["4"] and flag_values(command, "--out") == ["runs/reproduce"]


def test_make_reproduce_defaults_to_the_sweep_files_model_and_k() -> None:
    config = load_sweep(ROOT / "configs" / "reproduce.toml")
    command = eval_command()
    assert flag_values(command, "--model") == list(config.models)  # the model first, then every baseline
    assert set(config.models[1:]) == set(BASELINES) and config.episodes == 30
    assert flag_values(command, "--parallel") == [str(config.parallel)]
