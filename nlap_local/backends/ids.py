"""The backend ids in one table; every list of backend names (catalog, factory, model checks, CLI) derives from it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from nlap_local.core.registry import LazyRegistry

Runs = Literal["local", "server", "script"]


@dataclass(frozen=True)
class BackendId:
    """One backend: its id, the class that implements it ("module:Class", imported only when used), its
    aliases, and where it runs: "local" (a catalog file in this process), "server" (any catalog model
    behind an OpenAI-compatible server) or "script" (no model; tests and baselines)."""

    id: str
    target: str
    runs: Runs
    aliases: tuple[str, ...] = ()


TABLE = (
    BackendId("llama_cpp", "nlap_local.backends.llamacpp:LlamaCppBackend", "local", ("llama",)),
    BackendId("transformers", "nlap_local.backends.hf:TransformersBackend", "local", ("hf",)),
    BackendId("openai_http", "nlap_local.backends.openai_http:OpenAIHttpBackend", "server", ("http", "openai")),
    BackendId("scripted", "nlap_local.backends.scripted:ScriptedBackend", "script"),
)

BACKEND_IDS = tuple(b.id for b in TABLE)
RUNS: dict[str, Runs] = {b.id: b.runs for b in TABLE}
LOCAL_BACKENDS = tuple(b.id for b in TABLE if b.runs == "local")  # load a catalog file: from_entry
# a server batches requests as it likes, so a sweep's batch_invariant cannot hold there
SERVER_BATCHED = frozenset(b.id for b in TABLE if b.runs == "server")
CATALOG_BACKENDS = tuple(b.id for b in TABLE if b.runs != "script")  # what a catalog entry may list
BACKENDS = LazyRegistry("backend", {b.id: b.target for b in TABLE},
                        aliases={alias: b.id for b in TABLE for alias in b.aliases})
