"""The GGUF header reader: read once per file version, a changed file read again, an error never remembered."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from nlap_local.backends.gguf_header import read_gguf_info
from nlap_local.core.errors import ModelFileError
from tests.test_bad_inputs import gguf


def test_a_header_is_read_once_and_read_again_when_the_file_changes(tmp_path: Path) -> None:
    path = tmp_path / "m.gguf"
    path.write_bytes(gguf("llama"))
    first = read_gguf_info(path)
    assert (first.architecture, first.name, first.metadata_keys) == ("llama", "nlap test model",
                                                                      ("general.architecture", "general.name"))
    assert read_gguf_info(path) is first  # the same file, unchanged: not parsed again
    path.write_bytes(gguf("phi3"))  # another size
    assert read_gguf_info(path).architecture == "phi3"
    size = path.stat().st_size
    path.write_bytes(gguf("phi2"))  # the same size, a later modification time
    assert path.stat().st_size == size
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 1_000_000_000))
    assert read_gguf_info(path).architecture == "phi2"


def test_a_cut_header_is_refused_every_time(tmp_path: Path) -> None:
    path = tmp_path / "cut.gguf"
    path.write_bytes(gguf("llama")[:30])
    for _ in range(2):  # an error is not remembered as a result
        with pytest.raises(ModelFileError, match="truncated or corrupt"):
            read_gguf_info(path)
    path.write_bytes(gguf("llama"))
    assert read_gguf_info(path).architecture == "llama"
