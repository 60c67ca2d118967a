"""Server models by one string: a real llama_cpp.server serving two names is two columns; an absent name is refused."""

from __future__ import annotations

import json
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.fetch import require_cached
from nlap_local.backends.options import machine_threads
from tests.backends.backend_helpers import require_module
from tests.eval.test_real_server_sweep import free_port
from tests.waiting import wait_for

# zero_shot: the shortest prompt (the server evaluates each one whole, on one core under `make test`)
TINY = ("--tasks", "visual_manipulation", "--episodes", "1", "--condition", "zero_shot", "--max-tokens", "64")
NAMES = ["alpha", "beta"]


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def server(default_model: ModelEntry, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[int, str]]:
    """llama-cpp-python's server with its multi-model config file: one GGUF under two names."""
    require_module("llama_cpp")
    require_module("uvicorn")
    folder = tmp_path_factory.mktemp("server")
    port = free_port()
    config = {"host": "127.0.0.1", "port": port,
              "models": [{"model": str(require_cached(default_model)), "model_alias": name, "n_ctx": 2048,
                          "n_threads": machine_threads(), "n_threads_batch": machine_threads(), "verbose": False}
                         for name in NAMES]}
    (folder / "config.json").write_text(json.dumps(config), encoding="utf-8")
    log = folder / "server.log"
    with log.open("wb") as stderr:
        process = subprocess.Popen([sys.executable, "-m", "llama_cpp.server", "--config_file",
                                    str(folder / "config.json")], stdout=subprocess.DEVNULL, stderr=stderr)
    base_url = f"http://127.0.0.1:{port}/v1"

    def answers() -> bool:
        if process.poll() is not None:
            pytest.fail(f"llama_cpp.server exited with {process.returncode}: {log.read_bytes()[-500:]!r}")
        try:
            return bool(urllib.request.urlopen(base_url + "/models", timeout=5).read())
        except OSError:
            return False

    try:
        wait_for(answers, 300, "llama_cpp.server to answer on " + base_url)
        yield port, base_url
    finally:
        process.terminate()
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.mark.slow
def test_two_server_models_by_one_string_each_give_two_columns(server: tuple[int, str], tmp_path: Path,
                                                               nlap_home: Path) -> None:
    port, base_url = server
    out = tmp_path / "run"
    # the general spelling and the llama.cpp-server shorthand; neither names a dialect: the server is asked
    done = nlap("eval", *TINY, "--model", f"openai:{base_url}#alpha", "--model", f"llama-server:{port}/beta",
                "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    records = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    assert sorted(r["model"] for r in records) == [f"openai:{base_url}#{name}" for name in NAMES]
    for record in records:
        name = record["model"].rpartition("#")[2]
        assert record["backend"] == "openai_http" and record["model_sha256"] == ""
        # what ran is what the server said it serves, and how it was asked (llama-cpp-python: owned_by "me" -> gbnf)
        assert record["settings"]["model_origin"] == {
            "base_url": base_url, "model": name, "dialect": "gbnf",
            "served": {"id": name, "object": "model", "owned_by": "me", "permissions": []}}
        assert record["constraint"]["enforced_by"] == "gbnf"
        assert record["prompt_tokens"] > 0 and 0 < record["completion_tokens"] <= 64
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "| alpha zero_shot | beta zero_shot |" in report, report[:2000]  # two columns, named by the served names


def test_a_name_the_server_does_not_serve_is_refused_with_what_it_serves(server: tuple[int, str], tmp_path: Path,
                                                                         nlap_home: Path) -> None:
    _, base_url = server
    done = nlap("eval", *TINY, "--model", f"openai:{base_url}#gamma", "--out", str(tmp_path / "run"))
    assert done.returncode == 2, done.stderr
    assert (f"error: The server at {base_url} does not serve a model named 'gamma'; it serves: alpha, beta."
            in done.stderr) and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run" / "records.jsonl").exists()
