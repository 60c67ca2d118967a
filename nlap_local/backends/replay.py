"""A replay cache: completions recorded under a key of backend, model sha256, request and package version."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import replace
from pathlib import Path

from nlap_local import __version__
from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.errors import ReplayMissError
from nlap_local.backends.protocol import Backend, Completion, GenerationRequest
from nlap_local.core.hashing import sha256_text
from nlap_local.core.paths import cache_writes, nlap_home

MODES = ("record", "replay", "auto")


def replay_key(backend: str, model_sha256: str, model_id: str, request: GenerationRequest) -> str:
    """The cache key: everything that decides the completion, hashed."""
    blob = json.dumps({"backend": backend, "model_sha256": model_sha256, "model": model_id,
                       "request": request.to_dict(), "nlap_local": __version__}, sort_keys=True)
    return sha256_text(blob)


class ReplayBackend:
    """Wraps a backend. "record": always generate and store; "replay": only stored completions (a miss
    raises); "auto": stored if present, else generate and store. Stored completions come back with
    `replayed=True` and their original timings.

    In "replay" mode no inner backend is needed: give `backend_name`, `model_id` and `model_sha256` of
    the recording instead, so the keys match without loading a model. `capabilities` defaults to the inner
    backend's; without an inner one, give the recording backend's if you know them (else only determinism
    is claimed: a request always gets its stored completion).
    """

    def __init__(self, inner: Backend | None, folder: Path | None = None, mode: str = "auto", *,
                 backend_name: str | None = None, model_id: str | None = None,
                 model_sha256: str | None = None, capabilities: Capabilities | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"replay mode must be one of {MODES}")
        if inner is None and (mode != "replay" or backend_name is None or model_id is None):
            raise ValueError("without an inner backend, use mode='replay' and name backend_name and model_id")
        self.inner = inner
        self.folder = folder or nlap_home() / "replay"
        self.mode = mode
        self.name = backend_name or (inner.name if inner else "")
        self.model_id = model_id or (inner.model_id if inner else "")
        self.model_sha256 = model_sha256 if model_sha256 is not None else (inner.model_sha256 if inner else "")
        self._capabilities = capabilities

    @property
    def capabilities(self) -> Capabilities:
        """Those given when built, else the inner backend's, else determinism and pictures (a recording)."""
        if self._capabilities is not None:
            return self._capabilities
        # without a model, what was recorded is answered, pictures included (they are keyed by sha256)
        return self.inner.capabilities if self.inner is not None else Capabilities(deterministic=True, images=True)

    def path_for(self, request: GenerationRequest) -> Path:
        """The file that holds (or would hold) the completion for `request`."""
        key = replay_key(self.name, self.model_sha256, self.model_id, request)
        return self.folder / key[:2] / f"{key}.json"

    def generate(self, request: GenerationRequest) -> Completion:
        """A stored completion or a fresh one, per the mode."""
        path = self.path_for(request)
        if self.mode != "record" and path.is_file():
            stored = json.loads(path.read_text(encoding="utf-8"))
            return replace(Completion.from_dict(stored["completion"]), replayed=True)
        if self.mode == "replay" or self.inner is None:
            raise ReplayMissError(f"No recorded completion for this request ({self.name}, {self.model_id}) "
                                  f"in {self.folder}.", hint="Record it first with mode='record' or 'auto'.")
        completion = self.inner.generate(request)
        self._store(path, request, completion)
        return completion

    def _store(self, path: Path, request: GenerationRequest, completion: Completion) -> None:
        record = {"backend": self.name, "model": self.model_id, "model_sha256": self.model_sha256,
                  "nlap_local": __version__, "request": request.to_dict(), "completion": completion.to_dict()}
        with cache_writes("a replay record"):
            path.parent.mkdir(parents=True, exist_ok=True)
            handle, temp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(handle, "w", encoding="utf-8") as out:
                json.dump(record, out, indent=1, ensure_ascii=False)
            os.replace(temp, path)  # readers never see half a record

    def close(self) -> None:
        """Close the inner backend."""
        if self.inner is not None:
            self.inner.close()
