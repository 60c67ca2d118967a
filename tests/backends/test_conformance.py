"""One conformance suite: every backend id through `check_backend` (real models, real servers, no stand-ins)."""

from __future__ import annotations

import contextlib
import functools
import json
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from nlap_local.backends.catalog import DEFAULT_MODEL
from nlap_local.backends.check import check_backend
from nlap_local.backends.factory import load_local_backend
from nlap_local.backends.http_dialects import DIALECTS
from nlap_local.backends.ids import BACKEND_IDS
from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend
from nlap_local.backends.protocol import Backend, GenerationRequest
from nlap_local.backends.replay import ReplayBackend
from nlap_local.backends.scripted import ScriptedBackend

from .backend_helpers import require_default_model, require_module
from .fault_server import fault_stub

Case = Callable[[], contextlib.AbstractContextManager[Backend]]


def answer(request: GenerationRequest) -> str:
    """A scripted model that follows the check's yes/no schema and chats otherwise."""
    return json.dumps({"answer": "yes"}) if request.constraint else "Hello, robot."


@contextlib.contextmanager
def scripted() -> Iterator[Backend]:
    yield ScriptedBackend(answer)


@contextlib.contextmanager
def local(name: str) -> Iterator[Backend]:
    """The default model loaded through the factory, as a sweep loads it (its own instance: the check closes it)."""
    require_module("llguidance")
    require_module("llama_cpp" if name == "llama_cpp" else "torch")
    require_default_model()
    backend = load_local_backend(DEFAULT_MODEL, name)
    try:
        yield backend
    finally:
        backend.close()


@contextlib.contextmanager
def http(dialect: str) -> Iterator[Backend]:
    """The HTTP backend against the local fault server, which answers every request with a chat completion.

    Under gbnf the check also asks for free reasoning before the JSON; the script's fourth reply has it.
    """
    script = ["ok", "ok", "ok", 'ok:The red block is there.```json\n{"answer": "yes"}'] if dialect == "gbnf" else []
    with fault_stub(script) as server:
        yield OpenAIHttpBackend(HttpConfig(server.base_url, "m", dialect=dialect, backoff_s=0.01))


CASES: dict[str, dict[str, Case]] = {
    "scripted": {"scripted": scripted},
    "llama_cpp": {"llama_cpp": functools.partial(local, "llama_cpp")},
    "transformers": {"transformers": functools.partial(local, "transformers")},
    "openai_http": {f"openai_http-{d}": functools.partial(http, d) for d in DIALECTS},
}
# What each case may skip: checks that do not apply to what the backend declares. Anything else must pass.
SERVER_SKIPS = {"local_surface", "deterministic", "prefix_reuse", "seeded_sampling"}
SKIPS = {"scripted": {"local_surface", "prefix_reuse", "seeded_sampling", "free_reasoning"},
         "llama_cpp": set(), "transformers": set(),
         "openai_http-json_schema": SERVER_SKIPS, "openai_http-json_object": SERVER_SKIPS,
         "openai_http-gbnf": SERVER_SKIPS, "openai_http-none": SERVER_SKIPS | {"free_reasoning"}}
ALL_CASES = {name: case for cases in CASES.values() for name, case in cases.items()}
PULLS = {*CASES["llama_cpp"], *CASES["transformers"]}  # local() pulls the default model from PyPI on a fresh machine


def test_every_backend_id_has_a_conformance_case() -> None:
    assert set(CASES) == set(BACKEND_IDS), "a new backend needs a case here (and in SKIPS)"
    assert set(ALL_CASES) == set(SKIPS)


@pytest.mark.parametrize("case", [pytest.param(name, marks=[pytest.mark.network] if name in PULLS else [])
                                  for name in sorted(ALL_CASES)])
def test_backend_passes_check_backend(case: str) -> None:
    with ALL_CASES[case]() as backend:
        report = check_backend(backend)
    assert report.ok, str(report)
    assert report.capabilities == backend.capabilities
    assert {r.name for r in report.results if r.status == "skip"} == SKIPS[case], str(report)


def test_replay_backend_passes_recording_and_replaying(tmp_path: Path) -> None:
    recording = check_backend(ReplayBackend(ScriptedBackend(answer), tmp_path, mode="auto"))
    assert recording.ok, str(recording)
    offline = ReplayBackend(None, tmp_path, mode="replay", backend_name="scripted", model_id="scripted",
                            model_sha256="")
    replayed = check_backend(offline)
    assert replayed.ok, str(replayed)
    assert replayed.result("deterministic").status == "pass"
