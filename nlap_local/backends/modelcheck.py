"""Checks a catalog model's file before a loader touches it, and explains a GGUF that llama.cpp refuses."""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from pathlib import Path

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.errors import BackendError
from nlap_local.backends.ids import LOCAL_BACKENDS
from nlap_local.core.errors import ConfigError


def check_model_file(entry: ModelEntry, backend: str) -> Path | None:
    """The verified file of `entry` for a local backend (None for a server): size, sha stamp, GGUF header.

    Size and the sha256 stamp written by the last full hash are checked on every call (well under a
    millisecond); a file without a matching stamp is hashed in full first (0.1 s for the 98 MB default
    model, about 1.4 s for 491 MB). A wrong file raises ModelFileError with the command that re-fetches it.
    """
    if backend not in LOCAL_BACKENDS:
        return None
    if entry.format == "hf_folder" and entry.local_path is not None:
        return entry.local_path  # hashed when its reference resolved; transformers reads it where it is
    from nlap_local.backends.fetch import require_cached
    from nlap_local.backends.gguf_header import read_gguf_info

    path = require_cached(entry)
    found = read_gguf_info(path).architecture
    if found != entry.architecture:
        raise ConfigError(f"{path} is a '{found}' GGUF, but its catalog entry {entry.catalog_path} says "
                          f"architecture = '{entry.architecture}'.",
                          hint=f"Correct the entry's architecture to '{found}' (the file's general.architecture).")
    return path


def explain_llama_failure(entry: ModelEntry, path: Path) -> BackendError:
    """A load failure that names the file, its architecture and llama.cpp's own reason."""
    import llama_cpp

    reason = _llama_reason(path)
    said = f" llama.cpp says: {reason}." if reason else ""
    if reason and "unknown model architecture" in reason:
        hint = (f"This build (llama-cpp-python {llama_cpp.__version__}) cannot run '{entry.architecture}' models; "
                "use a model of an architecture it supports, or a newer llama-cpp-python.")
    elif entry.local_path is not None:
        hint = "The file may be damaged or cut short; compare it with where it came from."
    else:
        hint = f"If the file is damaged, re-fetch it with: nlap models pull {entry.id} --force"
    return BackendError(f"llama.cpp could not load {path} (model '{entry.ref}', GGUF architecture "
                        f"'{entry.architecture}').{said}", hint=hint)


def _llama_reason(path: Path) -> str | None:
    """llama.cpp's error line for `path`, from a vocabulary-only reload with its C log caught (the load was quiet)."""
    import sys

    import llama_cpp

    with tempfile.TemporaryFile() as log:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(log.fileno(), 2)
        try:
            with contextlib.suppress(Exception):
                llama_cpp.Llama(str(path), vocab_only=True, verbose=True).close()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        log.seek(0)
        text = log.read().decode("utf-8", errors="replace")
    reasons = re.findall(r"error loading model: (.+)", text)
    return reasons[-1].strip().rstrip(".") if reasons else None
