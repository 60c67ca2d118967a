"""Where the kit keeps its caches and finds its data folders."""

from __future__ import annotations

import os
from pathlib import Path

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
