"""`load_backend`: catalog id and backend name to a backend, with helpful errors."""

from __future__ import annotations

import pytest

from nlap_local.backends.errors import BackendError
from nlap_local.backends.factory import BACKENDS, load_backend
from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend
from nlap_local.core.errors import UnknownNameError


def test_unknown_backend_suggests_the_closest() -> None:
    with pytest.raises(UnknownNameError, match="llama_cpp"):
        load_backend(None, "llama_cp")


def test_a_model_on_a_backend_it_does_not_list_is_refused() -> None:
    with pytest.raises(BackendError, match="does not run on the transformers backend"):
        load_backend("gemma3-270m-q4_k_m", "hf")


def test_http_backend_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NLAP_OPENAI_BASE_URL", "http://127.0.0.1:1/v1")
    monkeypatch.setenv("NLAP_OPENAI_DIALECT", "gbnf")
    monkeypatch.delenv("NLAP_OPENAI_MODEL", raising=False)
    backend = load_backend("smollm2-135m-instruct-q4_1", "http")
    assert isinstance(backend, OpenAIHttpBackend)
    assert backend.config.model == "smollm2-135m-instruct-q4_1" and backend.config.dialect == "gbnf"
    assert len(backend.model_sha256) == 64  # the catalog's, recorded as the weights' identity


def test_http_backend_needs_a_url(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NLAP_OPENAI_BASE_URL", raising=False)
    with pytest.raises(BackendError, match="NLAP_OPENAI_BASE_URL"):
        HttpConfig.from_env("m")


def test_every_registered_backend_resolves() -> None:
    for name in BACKENDS:
        assert BACKENDS.load(name).name == name
