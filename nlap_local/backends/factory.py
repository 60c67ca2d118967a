"""Builds a backend for a catalog model: a lazy table of backend classes and one `load_backend` call."""

from __future__ import annotations

from typing import Any

from nlap_local.backends.catalog import DEFAULT_MODEL, get_entry
from nlap_local.backends.errors import BackendError
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import Backend
from nlap_local.core.registry import LazyRegistry

BACKENDS = LazyRegistry("backend", {
    "llama_cpp": "nlap_local.backends.llamacpp:LlamaCppBackend",
    "transformers": "nlap_local.backends.hf:TransformersBackend",
    "openai_http": "nlap_local.backends.openai_http:OpenAIHttpBackend",
    "scripted": "nlap_local.backends.scripted:ScriptedBackend",
}, aliases={"llama": "llama_cpp", "hf": "transformers", "http": "openai_http", "openai": "openai_http"})


def load_backend(model_id: str | None = None, backend: str | None = None, *,
                 options: LocalOptions | None = None, http: Any = None) -> Backend:
    """The backend for catalog model `model_id` (default: the kit's default model).

    `backend` defaults to the entry's first listed backend. For "openai_http", `http` is an HttpConfig
    (else it is read from NLAP_OPENAI_* variables, with the catalog id as the model name unless
    NLAP_OPENAI_MODEL is set) and the catalog's sha256 is recorded as the weights' identity.
    """
    entry = get_entry(model_id or DEFAULT_MODEL)
    name = BACKENDS.canonical(backend or entry.backends[0])
    if name == "scripted":
        raise BackendError("The scripted backend is built directly: ScriptedBackend(replies).")
    if name == "openai_http":
        import os

        from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend

        config = http or HttpConfig.from_env(os.environ.get("NLAP_OPENAI_MODEL") or entry.id)
        return OpenAIHttpBackend(config, entry.id, entry.sha256)
    if name not in entry.backends:
        raise BackendError(f"Model '{entry.id}' does not run on the {name} backend; it lists "
                           f"{', '.join(entry.backends)}.")
    cls = BACKENDS.load(name)
    backend_object: Backend = cls.from_entry(entry, options)
    return backend_object
