"""An HTTP-backend sweep through a real llama_cpp.server: plans parse and execute, records have the in-process form."""

from __future__ import annotations

import contextlib
import json
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Iterator, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.fetch import require_cached
from nlap_local.backends.options import machine_threads
from nlap_local.eval.run import run_sweep
from nlap_local.eval.store import RecordStore
from nlap_local.eval.sweep import SweepConfig, validate
from nlap_local.policy.execute import BACKEND_ERROR, NO_VALID_PLAN, REASONS
from nlap_local.policy.parse import parse_plan
from tests.backends.backend_helpers import require_module
from tests.waiting import wait_for

# Two pick-and-place cells at seed 0 (cot, the catalog's greedy decoding): measured on the 2-core machine at
# about 45 s through the server (its GBNF sampler masks the whole vocabulary each token) and 25 s in process.
TASKS = ("visual_manipulation", "rotate")
CELLS = {("visual_manipulation", 0), ("rotate", 0)}
# A failed episode has a reason and an invalid plan a plan_error; either may be None in the other run.
NULLABLE = frozenset({"reason", "plan_error"})
# The sweep's cells must not fail on the backend's per-request deadline (default 120 s) on a loaded machine;
# pytest-timeout ends a hung run.
HTTP_TIMEOUT_S = "3600"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def llama_cpp_server(model: Path, alias: str, log: Path) -> Iterator[str]:
    """`python -m llama_cpp.server` on 127.0.0.1 serving `model` as `alias`; yields its /v1 base URL."""
    require_module("llama_cpp")
    require_module("uvicorn")
    port = free_port()
    # n_ctx 4096 is what the in-process backend uses for this model: min(catalog context, 4096); threads: the
    # cores this process may use (one under `make test`'s workers; more threads than cores spin and stall)
    threads = str(machine_threads())
    command = [sys.executable, "-m", "llama_cpp.server", "--model", str(model), "--model_alias", alias,
               "--host", "127.0.0.1", "--port", str(port), "--n_threads", threads, "--n_threads_batch", threads,
               "--n_ctx", "4096", "--verbose", "false"]
    with log.open("wb") as stderr:  # a file, not a pipe: nobody reads it while the server runs
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr)
    base_url = f"http://127.0.0.1:{port}/v1"

    def serves_the_model() -> bool:
        if process.poll() is not None:
            pytest.fail(f"llama_cpp.server exited with {process.returncode}: {log.read_bytes()[-500:]!r}")
        try:
            models = json.loads(urllib.request.urlopen(base_url + "/models", timeout=5).read())
        except OSError:
            return False
        return [m["id"] for m in models["data"]] == [alias]

    try:
        wait_for(serves_the_model, 300, "llama_cpp.server to answer on " + base_url)
        yield base_url
    finally:
        process.terminate()
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def sweep_config(model: str, backend: str) -> SweepConfig:
    return validate(SweepConfig(tasks=TASKS, episodes=1, models=(model,), conditions=("cot",), backend=backend,
                                workers=1))


def records_by_cell(run: Path) -> dict[tuple[str, int], dict[str, Any]]:
    return {(r["task"], r["seed"]): r for r in RecordStore(run / "records.jsonl").load().records}


def transcript(run: Path, record: Mapping[str, Any]) -> dict[str, Any]:
    return json.loads((run / record["transcript"]).read_text(encoding="utf-8"))


def served_sweep(model: ModelEntry, folder: Path, parallel: int = 1, condition: str = "cot") -> Path:
    """The sweep with backend "openai_http", configured the way a user does it: NLAP_OPENAI_* variables."""
    with llama_cpp_server(require_cached(model), model.id, folder / "server.log") as base_url, \
            pytest.MonkeyPatch.context() as env:
        env.setenv("NLAP_OPENAI_BASE_URL", base_url)
        env.setenv("NLAP_OPENAI_DIALECT", "gbnf")  # llama-cpp-python answers json_schema with a 500
        env.setenv("NLAP_OPENAI_TIMEOUT", HTTP_TIMEOUT_S)
        for name in ("NLAP_OPENAI_MODEL", "NLAP_OPENAI_API_KEY", "OPENAI_API_KEY"):
            env.delenv(name, raising=False)
        config = replace(sweep_config(model.id, "openai_http"), parallel=parallel, conditions=(condition,))
        result = run_sweep(config, folder / "run", progress=False)
    assert (result.ran, result.backend_failures) == (len(CELLS), 0)
    return folder / "run"


@pytest.fixture(scope="module")
def http_run(default_model: ModelEntry, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return served_sweep(default_model, tmp_path_factory.mktemp("http"))


@pytest.fixture(scope="module")
def in_process_run(default_model: ModelEntry, http_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same cells on the in-process llama_cpp backend (after `http_run`, whose server is stopped by then)."""
    run = tmp_path_factory.mktemp("in-process") / "run"
    result = run_sweep(sweep_config(default_model.id, "llama_cpp"), run, progress=False)
    assert (result.ran, result.backend_failures) == (len(CELLS), 0)
    return run


@pytest.mark.slow
def test_http_episodes_parse_execute_and_are_classified(http_run: Path, default_model: ModelEntry) -> None:
    records = records_by_cell(http_run)
    assert set(records) == CELLS
    for record in records.values():
        assert (record["backend"], record["settings"]["backend"]) == ("openai_http", "openai_http")
        assert (record["model"], record["model_sha256"]) == (default_model.id, default_model.sha256)
        # the server's GBNF grammar ended the output, never max_tokens, and the server reported its usage
        assert record["finish_reason"] == "stop" and record["prompt_tokens"] > 0 and record["completion_tokens"] > 0
        assert record["valid_plan"] and record["plan_error"] is None
        parsed = parse_plan(record["raw_output"], None)  # cot asks for the reasoning as the first JSON field
        assert parsed.valid and parsed.reasoning
        assert record["plan"] == {"reasoning": list(parsed.reasoning), "actions": [a.to_dict() for a in parsed.actions]}
        assert 1 <= record["steps"] <= len(parsed.actions)
        assert record["success"] == (record["reason"] is None)
        if not record["success"]:
            assert record["reason"] in REASONS and record["reason"] not in (NO_VALID_PLAN, BACKEND_ERROR)
        assert isinstance(record["detail"], str) and record["detail"]
        document = transcript(http_run, record)
        assert document["plan"]["raw_text"] == record["raw_output"]
        assert document["outcome"]["reason"] == record["reason"]
        steps = document["outcome"]["steps"]
        assert [s["planned"] for s in steps] == record["plan"]["actions"][:len(steps)]
        assert len(steps) == record["steps"]


def form_differences(a: Any, b: Any, path: str = "") -> list[str]:
    """Where two JSON values differ in form: keys, the types of values, the form of list items (content aside)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in the {'first' if k in a else 'second'}" for k in sorted(set(a) ^ set(b))]
        for key in sorted(set(a) & set(b)):
            out.extend(form_differences(a[key], b[key], f"{path}.{key}"))
        return out
    if isinstance(a, list) and isinstance(b, list):
        items = [*a, *b]  # the kit's lists are homogeneous: every item has the first one's form
        return [d for item in items[1:] for d in form_differences(items[0], item, f"{path}[]")]
    optional = path.rpartition(".")[2] in NULLABLE and all(v is None or isinstance(v, str) for v in (a, b))
    if type(a) is not type(b) and not optional:
        return [f"{path}: {type(a).__name__} vs {type(b).__name__}"]
    return []


def test_form_differences_sees_keys_and_types_not_content() -> None:
    record = {"reason": "nothing_picked", "steps": 1, "plan": {"actions": [{"x": 1.0}]}, "seconds": {"plan": 0.5}}
    same_form = {"reason": None, "steps": 3, "plan": {"actions": []}, "seconds": {"plan": 9.0}}
    assert form_differences(record, same_form) == []
    other = {"reason": 7, "steps": "1", "plan": {"actions": [{"x": 1}]}, "seconds": {"plan": 0.5, "extra": 0.0}}
    assert form_differences(record, other) == [".plan.actions[].x: float vs int", ".reason: str vs int",
                                               ".seconds.extra: only in the second", ".steps: int vs str"]


@pytest.mark.slow
def test_http_records_have_the_in_process_records_form(http_run: Path, in_process_run: Path) -> None:
    http, local = records_by_cell(http_run), records_by_cell(in_process_run)
    assert set(http) == set(local) == CELLS
    for cell in sorted(CELLS):
        assert form_differences(http[cell], local[cell]) == [], cell
        assert form_differences(transcript(http_run, http[cell]), transcript(in_process_run, local[cell])) == [], cell
        assert local[cell]["backend"] == "llama_cpp" and local[cell]["valid_plan"]
        assert http[cell]["transcript"] == local[cell]["transcript"]  # the same run-folder layout
        # what the model was given is the same on both backends: only the backend setting differs ...
        assert {**http[cell]["settings"], "backend": "-"} == {**local[cell]["settings"], "backend": "-"}
        for field in ("decoding", "prompt_hash", "example_task", "model_sha256", "task_version", "task_code"):
            assert http[cell][field] == local[cell][field], field
        # ... and the server's chat template renders the prompt to the very tokens the kit's rendering gives
        assert http[cell]["prompt_tokens"] == local[cell]["prompt_tokens"]


@pytest.mark.slow
def test_two_requests_in_flight_to_the_server_give_valid_classified_records(default_model: ModelEntry,
                                                                              tmp_path: Path) -> None:
    """`--parallel 2` sends both episodes' requests at once (llama-cpp-python's server answers them one after
    the other; servers with slots batch them): each record is its own episode's, valid and classified. In
    `zero_shot`, the shortest prompts: the server evaluates each prompt whole."""
    run = served_sweep(default_model, tmp_path, parallel=2, condition="zero_shot")
    records = records_by_cell(run)
    assert set(records) == CELLS
    for record in records.values():
        assert record["parallel"] == 2 and record["settings"]["parallel"] == 2
        assert record["valid_plan"] and record["finish_reason"] == "stop"
        assert record["success"] == (record["reason"] is None)
        assert transcript(run, record)["plan"]["raw_text"] == record["raw_output"]
