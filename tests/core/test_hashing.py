"""Streaming sha256 of files (with progress callbacks) and of UTF-8 text."""

from __future__ import annotations

import hashlib
from pathlib import Path

from nlap_local.core.hashing import CHUNK, sha256_file, sha256_text

ABC = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"  # FIPS 180-2 test vector
EMPTY = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"


def test_text_hash_matches_the_standard_vector() -> None:
    assert sha256_text("abc") == ABC
    assert sha256_text("") == EMPTY


def test_text_is_hashed_as_utf8() -> None:
    assert sha256_text("café") == hashlib.sha256("café".encode()).hexdigest()
    assert sha256_text("café") != hashlib.sha256("café".encode("latin-1")).hexdigest()


def test_file_hash_equals_the_hash_of_its_bytes(tmp_path: Path) -> None:
    data = bytes(range(256)) * 9000  # larger than one chunk, not a multiple of it
    path = tmp_path / "blob.bin"
    path.write_bytes(data)
    assert sha256_file(path) == hashlib.sha256(data).hexdigest()
    (tmp_path / "abc.txt").write_bytes(b"abc")
    assert sha256_file(tmp_path / "abc.txt") == ABC == sha256_text("abc")


def test_progress_reports_every_chunk_in_order(tmp_path: Path) -> None:
    path = tmp_path / "blob.bin"
    path.write_bytes(b"\x01" * (2 * CHUNK + 5))
    seen: list[int] = []
    sha256_file(path, seen.append)
    assert seen == [CHUNK, CHUNK, 5]


def test_an_empty_file_reports_no_progress(tmp_path: Path) -> None:
    path = tmp_path / "empty"
    path.write_bytes(b"")
    seen: list[int] = []
    assert sha256_file(path, seen.append) == EMPTY
    assert seen == []
