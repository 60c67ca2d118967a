"""`load_backend`: catalog id and backend name to a backend, with helpful errors."""

from __future__ import annotations

import pytest

from nlap_local.backends import catalog, factory, modelcheck
from nlap_local.backends.errors import BackendError
from nlap_local.backends.factory import BACKENDS, load_backend, load_local_backend
from nlap_local.backends.http_dialects import DIALECTS
from nlap_local.backends.ids import BACKEND_IDS, CATALOG_BACKENDS, LOCAL_BACKENDS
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
    assert tuple(BACKENDS) == BACKEND_IDS
    for name in BACKENDS:
        assert BACKENDS.load(name).name == name
    for name in LOCAL_BACKENDS:  # the class protocol load_backend builds them through
        assert callable(BACKENDS.load(name).from_entry)


def test_every_list_of_backend_ids_derives_from_one_table() -> None:
    assert CATALOG_BACKENDS == ("llama_cpp", "transformers", "openai_http")
    assert LOCAL_BACKENDS == ("llama_cpp", "transformers")
    assert modelcheck.LOCAL_BACKENDS is LOCAL_BACKENDS and factory.LOCAL_BACKENDS is LOCAL_BACKENDS
    assert catalog.CATALOG_BACKENDS is CATALOG_BACKENDS
    assert set(LOCAL_BACKENDS) < set(CATALOG_BACKENDS) < set(BACKEND_IDS)
    assert [BACKENDS.canonical(a) for a in ("llama", "hf", "http", "openai")] == [
        "llama_cpp", "transformers", "openai_http", "openai_http"]


def test_local_classes_declare_fixed_capabilities() -> None:
    for name in LOCAL_BACKENDS:
        caps = BACKENDS.load(name).capabilities  # a class attribute: readable before any model loads
        assert caps.constraint == "llguidance" and caps.token_ids and caps.prefix_reuse
    assert BACKENDS.load("llama_cpp").capabilities.fast_forward
    assert not BACKENDS.load("transformers").capabilities.fast_forward
    assert BACKENDS.load("llama_cpp").capabilities.multi_sequence  # LocalOptions.sequences decides how many
    assert not BACKENDS.load("transformers").capabilities.multi_sequence


@pytest.mark.parametrize("dialect", sorted(DIALECTS))
def test_http_capabilities_follow_the_configured_dialect(dialect: str) -> None:
    caps = OpenAIHttpBackend(HttpConfig("http://127.0.0.1:1/v1", "m", dialect=dialect)).capabilities
    assert caps.constraint == dialect
    assert caps.free_reasoning == (dialect == "gbnf")
    assert not (caps.prefix_reuse or caps.token_ids or caps.deterministic)
    assert caps.multi_sequence  # concurrent requests; `sequences` (--parallel) decides how many


def test_load_local_backend_refuses_a_server_backend() -> None:
    with pytest.raises(BackendError, match="does not run a model in this process"):
        load_local_backend(None, "http")
