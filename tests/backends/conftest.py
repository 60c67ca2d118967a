"""Fixtures for the backend tests: the plan schema and backends loaded once per session."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.benchmarks.backends import plan_schema

from .backend_helpers import IDS, planning_request, require_module


def warm_up(backend: Any) -> None:
    """One short run first: the first generation after the other backend ran in this process is several
    times slower (llama.cpp and torch each bring an OpenMP runtime; 2 cores), later ones are not."""
    backend.generate(planning_request(None, max_tokens=16))
    backend.reset()


@pytest.fixture(scope="session")
def plan_constraint() -> OutputConstraint:
    """One action at most, so a test generation stays short."""
    return OutputConstraint.from_schema(plan_schema(IDS, max_actions=1), name="plan")


@pytest.fixture(scope="session")
def llama_backend(default_model: ModelEntry) -> Iterator[Any]:
    """SmolLM2 in llama.cpp, loaded once."""
    require_module("llama_cpp")
    require_module("llguidance")
    from nlap_local.backends.llamacpp import LlamaCppBackend

    backend = LlamaCppBackend.from_entry(default_model)
    warm_up(backend)
    yield backend
    backend.close()


@pytest.fixture(scope="session")
def hf_backend(default_model: ModelEntry) -> Iterator[Any]:
    """SmolLM2 in transformers from the same GGUF (converted once into $NLAP_HOME/hf, reused by reruns)."""
    require_module("torch")
    require_module("transformers")
    require_module("llguidance")
    from nlap_local.backends.hf import TransformersBackend

    backend = TransformersBackend.from_entry(default_model)
    warm_up(backend)
    yield backend
    backend.close()
