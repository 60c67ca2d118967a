"""Versions of the libraries that shape a result (inference, grammar, simulation), read without importing them."""

from __future__ import annotations

import functools
from importlib import metadata

PACKAGES = ("llama-cpp-python", "llguidance", "pybullet", "numpy", "torch", "transformers")


@functools.lru_cache(maxsize=1)
def package_versions() -> dict[str, str]:
    """{distribution: version} for the PACKAGES installed here (a missing extra is simply absent)."""
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out
