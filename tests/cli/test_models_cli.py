"""`nlap models path` and `nlap models remove` on a model pulled offline from a `path` source."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.backends import fetch
from nlap_local.backends.catalog import get_entry

MODEL = "tiny-test"
DATA = b"GGUF" + hashlib.sha256(b"tiny-test").digest() * 100


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True,
                          env={**os.environ, "NLAP_DEBUG": ""}, timeout=120, check=False)


@pytest.fixture
def pulled(nlap_home: Path, tmp_path: Path) -> Path:
    """A user catalog entry whose `path` source is a file on disk, pulled into the isolated cache."""
    source = tmp_path / "downloads" / "tiny.gguf"
    source.parent.mkdir()
    source.write_bytes(DATA)
    catalog = nlap_home / "catalog"
    catalog.mkdir(parents=True)
    (catalog / f"{MODEL}.toml").write_text(
        f'id = "{MODEL}"\nname = "Tiny"\nbackends = ["llama_cpp"]\narchitecture = "llama"\nfile = "tiny.gguf"\n'
        f'sha256 = "{hashlib.sha256(DATA).hexdigest()}"\nsize = {len(DATA)}\ncontext_length = 128\n'
        f'[[sources]]\nkind = "path"\npath = "{source}"\n')
    return fetch.pull(get_entry(MODEL), show_progress=False)


def test_path_prints_the_cached_file(pulled: Path, nlap_home: Path) -> None:
    done = nlap("models", "path", MODEL)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"{nlap_home / 'models' / MODEL / 'tiny.gguf'}\n"
    assert Path(done.stdout.strip()) == pulled and pulled.read_bytes() == DATA


def test_remove_deletes_the_file_and_path_then_says_how_to_pull_again(pulled: Path, tmp_path: Path) -> None:
    removed = nlap("models", "remove", MODEL)
    assert removed.returncode == 0, removed.stderr
    assert removed.stdout == f"removed {pulled}\n"
    assert not pulled.exists() and not pulled.parent.exists()  # the verification marker goes with it
    assert (tmp_path / "downloads" / "tiny.gguf").read_bytes() == DATA  # the source is not the cache's to delete
    gone = nlap("models", "path", MODEL)
    assert gone.returncode == 1 and gone.stdout == ""
    assert f"error: Model '{MODEL}' is not in the cache ({pulled} does not exist)." in gone.stderr
    assert f"Fetch it with: nlap models pull {MODEL}" in gone.stderr and "Traceback" not in gone.stderr
    again = nlap("models", "remove", MODEL)
    assert (again.returncode, again.stdout) == (0, f"{MODEL} was not cached\n")


def test_path_of_a_truncated_file_refuses_with_the_forced_re_pull(pulled: Path) -> None:
    pulled.write_bytes(DATA[:100])
    done = nlap("models", "path", MODEL)
    assert done.returncode == 1 and done.stdout == ""
    assert f"expected {len(DATA):,} bytes, found 100 bytes" in done.stderr
    assert f"Re-fetch it with: nlap models pull {MODEL} --force" in done.stderr


def test_remove_on_a_cache_it_cannot_write_is_the_cache_error(pulled: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import shutil

    from nlap_local.core.errors import CacheError

    def refuse(path: object, *args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(shutil, "rmtree", refuse)
    with pytest.raises(CacheError) as failed:
        fetch.remove(get_entry(MODEL))
    assert "NLAP_HOME" in str(failed.value) and "Permission denied" in str(failed.value)
    assert pulled.exists()
