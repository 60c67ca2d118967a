"""The GGUF header reader: what it reads, read once per file version, a changed file read again."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest

from nlap_local.backends.gguf_header import read_gguf_info
from nlap_local.core.errors import ModelFileError


def header(architecture: str, name: str = "nlap test model") -> bytes:
    """A well-formed GGUF v3 header (no tensors) with string keys only."""
    def text(value: str) -> bytes:
        data = value.encode()
        return struct.pack("<Q", len(data)) + data

    pairs = [("general.architecture", architecture), ("general.name", name)]
    body = b"".join(text(k) + struct.pack("<I", 8) + text(v) for k, v in pairs)
    return b"GGUF" + struct.pack("<IQQ", 3, 0, len(pairs)) + body


def test_a_header_is_read_once_and_read_again_when_the_file_changes(tmp_path: Path) -> None:
    path = tmp_path / "m.gguf"
    path.write_bytes(header("llama"))
    first = read_gguf_info(path)
    assert (first.architecture, first.name, first.metadata_keys) == ("llama", "nlap test model",
                                                                      ("general.architecture", "general.name"))
    assert read_gguf_info(path) is first  # the same file, unchanged: not parsed again
    path.write_bytes(header("qwen2", name="another"))  # another size
    assert (read_gguf_info(path).architecture, read_gguf_info(path).name) == ("qwen2", "another")
    path.write_bytes(header("phi3", name="another"))  # the same size, a later modification time
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 1_000_000_000))
    assert read_gguf_info(path).architecture == "phi3"


def test_a_cut_header_is_refused_every_time(tmp_path: Path) -> None:
    path = tmp_path / "cut.gguf"
    path.write_bytes(header("llama")[:30])
    for _ in range(2):  # an error is not remembered as a result
        with pytest.raises(ModelFileError, match="truncated or corrupt"):
            read_gguf_info(path)
    path.write_bytes(header("llama"))
    assert read_gguf_info(path).architecture == "llama"
