"""Builds a backend for a catalog model or reference: `load_backend` (any backend) and `load_local_backend`."""

from __future__ import annotations

from typing import Any

from nlap_local.backends.catalog import DEFAULT_MODEL, ModelEntry
from nlap_local.backends.errors import BackendError
from nlap_local.backends.ids import BACKENDS, LOCAL_BACKENDS, RUNS
from nlap_local.backends.modelcheck import check_model_file, explain_llama_failure
from nlap_local.backends.modelref import http_config, resolve_model
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import Backend, LocalBackend, LocalBackendClass


def load_backend(model_id: str | None = None, backend: str | None = None, *,
                 options: LocalOptions | None = None, http: Any = None) -> Backend:
    """The backend for `model_id`, a catalog id or a model reference (default: the kit's default model).

    `backend` defaults to the entry's first listed backend. A server model (`openai:URL#NAME`) runs on
    "openai_http" with the URL, name and dialect its reference resolved to. For a catalog model on
    "openai_http", `http` is an HttpConfig (else it is read from NLAP_OPENAI_* variables, with the catalog
    id as the model name unless NLAP_OPENAI_MODEL is set) and the catalog's sha256 is recorded as the
    weights' identity.
    """
    entry = resolve_model(model_id or DEFAULT_MODEL)
    name = _backend_name(entry, backend)
    if name == "openai_http":
        import os

        from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend

        if entry.format == "server":
            config = http or http_config(entry)
        else:
            config = http or HttpConfig.from_env(os.environ.get("NLAP_OPENAI_MODEL") or entry.id)
        return OpenAIHttpBackend(config, entry.id, entry.sha256, sequences=(options or LocalOptions()).sequences)
    return _load_local(entry, name, options)


def load_local_backend(model_id: str | None = None, backend: str | None = None, *,
                       options: LocalOptions | None = None) -> LocalBackend:
    """Like `load_backend`, for a backend that runs the model in this process (ids.LOCAL_BACKENDS)."""
    entry = resolve_model(model_id or DEFAULT_MODEL)
    name = _backend_name(entry, backend)
    if name not in LOCAL_BACKENDS:
        raise BackendError(f"The {name} backend does not run a model in this process; local backends are "
                           f"{', '.join(LOCAL_BACKENDS)}.")
    return _load_local(entry, name, options)


def _load_local(entry: ModelEntry, name: str, options: LocalOptions | None) -> LocalBackend:
    path = check_model_file(entry, name)  # a wrong file is refused here, before any loader opens it
    cls: LocalBackendClass = BACKENDS.load(name)
    try:
        return cls.from_entry(entry, options)
    except BackendError as exc:
        if name == "llama_cpp" and path is not None and isinstance(exc.__cause__, ValueError | RuntimeError):
            raise explain_llama_failure(entry, path) from exc
        raise


def check_model(model_id: str, backend: str | None = None) -> None:
    """Refuse a missing, truncated, corrupt or mislabelled model file (or an absent server model) before a
    sweep starts."""
    entry = resolve_model(model_id)
    check_model_file(entry, _backend_name(entry, backend))


def _backend_name(entry: ModelEntry, backend: str | None) -> str:
    name = BACKENDS.canonical(backend or entry.backends[0])
    if RUNS[name] == "script":
        raise BackendError("The scripted backend is built directly: ScriptedBackend(replies).")
    if entry.format == "server" and RUNS[name] != "server":
        raise BackendError(f"{entry.ref} is a model on a server; it runs only on the openai_http backend, not {name}.",
                           hint="Drop --backend (or the sweep's backend), or name a local file instead.")
    if RUNS[name] != "server" and name not in entry.backends:  # any catalog model may sit behind a server
        raise BackendError(f"Model '{entry.ref}' does not run on the {name} backend; it lists "
                           f"{', '.join(entry.backends)}.")
    return name


def load_vision_backend(model: str, *, options: LocalOptions | None = None) -> Backend:
    """A backend that reads pictures (`capabilities.images`) for a model reference: a server model over HTTP
    (a VLM behind llama.cpp's server with its projector, vLLM, Ollama, LM Studio) or a local Hugging Face
    image-text-to-text folder on the transformers vision backend. A GGUF file or catalog id is refused: the
    kit's llama.cpp backend reads text only."""
    entry = resolve_model(model)
    if entry.format == "server":
        from nlap_local.backends.openai_http import OpenAIHttpBackend

        return OpenAIHttpBackend(http_config(entry), entry.id, entry.sha256,
                                 sequences=(options or LocalOptions()).sequences)
    if entry.format == "hf_folder":
        from nlap_local.backends.hf_vision import TransformersVisionBackend

        return TransformersVisionBackend.from_entry(entry, options)
    raise BackendError(f"{entry.ref} is a text model for the kit's llama.cpp backend, which reads no pictures.",
                       hint="Serve a GGUF vision model with its projector (llama-server -m MODEL.gguf --mmproj "
                            "MMPROJ.gguf) and name it llama-server/NAME, or name a transformers "
                            "image-text-to-text folder.")
