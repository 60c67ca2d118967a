"""Where the kit keeps its caches and finds its data folders."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from nlap_local.core.errors import CacheError

PACKAGE_DIR = Path(__file__).resolve().parent.parent
REPO_DIR = PACKAGE_DIR.parent


def nlap_home() -> Path:
    """The cache root: `$NLAP_HOME`, else `~/.cache/nlap-local`. Model weights live here, never in the repo."""
    env = os.environ.get("NLAP_HOME")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "nlap-local"


def models_cache_dir() -> Path:
    """Folder holding one sub-folder of weights per model id."""
    return nlap_home() / "models"


def data_dir(name: str) -> Path:
    """A top-level data folder of the kit (`models`, `prompts`, `fixtures`, `configs`).

    `$NLAP_<NAME>_DIR` overrides it; otherwise the folder beside the package (a source checkout).
    """
    env = os.environ.get(f"NLAP_{name.upper()}_DIR")
    return Path(env).expanduser() if env else REPO_DIR / name


@contextlib.contextmanager
def cache_writes(what: str) -> Iterator[None]:
    """Turns a failed write under the cache root into a CacheError that says how to move the cache."""
    try:
        yield
    except OSError as exc:
        home = nlap_home()
        where = "NLAP_HOME" if os.environ.get("NLAP_HOME") else "the default cache; NLAP_HOME moves it"
        target = f" ({exc.filename})" if exc.filename else ""
        raise CacheError(f"Cannot write {what} into the cache folder {home} ({where}): "
                         f"{exc.strerror or exc}{target}.",
                         hint="Set NLAP_HOME to a folder you can write to, or fix this one's permissions.") from exc
