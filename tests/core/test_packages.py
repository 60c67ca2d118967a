"""Versions of the result-shaping libraries, read from installed metadata without importing them."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from importlib import metadata

import pytest

from nlap_local.core import packages
from nlap_local.core.packages import PACKAGES, package_versions


@pytest.fixture
def fresh_cache() -> Iterator[None]:
    package_versions.cache_clear()
    yield
    package_versions.cache_clear()


def test_installed_packages_are_reported_with_their_metadata_version(fresh_cache: None) -> None:
    versions = package_versions()
    assert set(versions) <= set(PACKAGES)
    assert versions["pybullet"] == "3.2.7" and versions["numpy"] == metadata.version("numpy")  # core dependencies
    assert all(versions[name] == metadata.version(name) for name in versions)


def test_a_package_that_is_not_installed_is_simply_absent(fresh_cache: None, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(packages, "PACKAGES", ("numpy", "nlap-no-such-distribution"))
    assert package_versions() == {"numpy": metadata.version("numpy")}


def test_reading_versions_imports_none_of_the_heavy_libraries() -> None:
    script = ("import json, sys; from nlap_local.core.packages import package_versions; v = package_versions(); "
              "print(json.dumps([sorted(v), [m for m in ('torch', 'transformers', 'llama_cpp', 'llguidance', "
              "'pybullet', 'numpy') if m in sys.modules]]))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True)
    reported, imported = json.loads(done.stdout)
    assert "pybullet" in reported and imported == []
