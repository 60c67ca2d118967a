"""The `nlap` command line as a user runs it: a real subprocess, stdout JSON, one-paragraph errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local import __version__


def nlap(*args: str, home: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NLAP_HOME": str(home)}
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, env=env,
                          timeout=120, check=False)


def test_version_and_help(tmp_path: Path) -> None:
    assert nlap("--version", home=tmp_path).stdout.strip() == f"nlap, version {__version__}"
    for command in ([], ["models"], ["models", "list"], ["models", "pull"], ["models", "verify"],
                    ["models", "path"], ["models", "remove"], ["bench"]):
        result = nlap(*command, "--help", home=tmp_path)
        assert result.returncode == 0, result.stderr
        assert "Usage: nlap" in result.stdout


def test_models_list_json_is_one_document(tmp_path: Path) -> None:
    result = nlap("models", "list", "--json", home=tmp_path)
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    rows = {row["id"]: row for row in document["models"]}
    assert len(rows) == 4
    assert all(row["status"] == "missing" for row in rows.values())
    assert rows["smollm2-135m-instruct-q4_1"]["default"] is True
    assert rows["smollm2-135m-instruct-q4_1"]["size"] == 98_362_432
    assert document["cache"] == str(tmp_path / "models")


def test_models_list_table_shows_sizes_and_cache_state(tmp_path: Path) -> None:
    result = nlap("models", "list", home=tmp_path)
    assert result.returncode == 0
    for text in ("smollm2-135m-instruct-q4_1", "98.4 MB", "491.4 MB", "1.1 GB", "253.1 MB", "missing"):
        assert text in result.stdout


@pytest.mark.parametrize("command", [["models", "pull", "smolm2"], ["models", "verify", "smolm2"],
                                     ["models", "path", "smolm2"]])
def test_unknown_model_is_a_short_error(tmp_path: Path, command: list[str]) -> None:
    result = nlap(*command, home=tmp_path)
    assert result.returncode == 2
    assert result.stdout == ""
    assert "Did you mean 'smollm2-135m-instruct-q4_1'" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_path_and_verify_of_an_unpulled_model_say_how_to_fix(tmp_path: Path) -> None:
    for command in ("path", "verify"):
        result = nlap("models", command, "smollm2-135m-instruct-q4_1", home=tmp_path)
        assert result.returncode == 1
        assert "nlap models pull smollm2-135m-instruct-q4_1" in result.stderr
        assert "Traceback" not in result.stderr


def test_bad_catalog_file_is_reported_with_its_line(tmp_path: Path) -> None:
    user = tmp_path / "catalog"
    user.mkdir()
    (user / "mine.toml").write_text('id = "mine"\nnmae = "x"\n')
    result = nlap("models", "list", home=tmp_path)
    assert result.returncode == 2
    assert f"{user / 'mine.toml'}:2" in result.stderr and "'name'" in result.stderr
