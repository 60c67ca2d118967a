"""Streaming sha256 of files and byte streams."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

CHUNK = 1 << 20


def sha256_file(path: Path, on_progress: Callable[[int], None] | None = None) -> str:
    """Hex sha256 of a file read in 1 MiB chunks; `on_progress(n)` is called with each chunk's size."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        while chunk := handle.read(CHUNK):
            digest.update(chunk)
            if on_progress:
                on_progress(len(chunk))
    return digest.hexdigest()


def sha256_text(text: str) -> str:
    """Hex sha256 of a UTF-8 string (prompt hashes, cache keys)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
