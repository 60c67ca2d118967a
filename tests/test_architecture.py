"""Architecture guard: light imports stay light, and imports follow the layer arrows of ARCHITECTURE.md."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "nlap_local"
HEAVY = ("pybullet", "torch", "transformers", "llama_cpp", "llguidance")

# core <- sim <- tasks <- perception <- policy <- eval <- cli; core <- backends (policy receives a Backend)
ALLOWED = {
    "core": {"core"},
    "sim": {"core", "sim"},
    "tasks": {"core", "sim", "tasks"},
    "perception": {"core", "sim", "tasks", "perception"},
    "backends": {"core", "backends"},
    "policy": {"core", "sim", "tasks", "perception", "backends", "policy"},
    "eval": {"core", "sim", "tasks", "perception", "backends", "policy", "eval"},
    "cli": {"core", "sim", "tasks", "perception", "backends", "policy", "eval", "cli"},
}
# Modules a user or a planner test imports without wanting the simulator or a model runtime.
LIGHT = [
    "nlap_local", "nlap_local.core", "nlap_local.sim", "nlap_local.tasks", "nlap_local.perception",
    "nlap_local.backends", "nlap_local.policy", "nlap_local.eval", "nlap_local.cli",
    "nlap_local.backends.catalog", "nlap_local.backends.fetch", "nlap_local.backends.gguf_header",
    "nlap_local.tasks.spec", "nlap_local.perception.description", "nlap_local.sim.vocab",
    "nlap_local.backends.protocol", "nlap_local.backends.constraint", "nlap_local.backends.factory",
    "nlap_local.perception.space", "nlap_local.tasks.pools", "nlap_local.policy.schema",
    "nlap_local.eval.store", "nlap_local.eval.stats", "nlap_local.eval.paper",
]


def modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def layer_of(path: Path) -> str | None:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else None  # top-level files (__init__, __main__) sit above the layers


def imported_layers(path: Path) -> list[tuple[int, str]]:
    """(line, layer) for every nlap_local import in the file, including those inside functions."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            raise AssertionError(f"{path}:{node.lineno}: use absolute imports (nlap_local.x), not relative ones")
        for name in names:
            parts = name.split(".")
            if parts[0] == "nlap_local" and len(parts) > 1:
                found.append((node.lineno, parts[1]))
    return found


def test_layers_are_known_folders() -> None:
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders <= set(ALLOWED), f"new layer folders need a place in ALLOWED: {folders - set(ALLOWED)}"


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_follow_the_layer_arrows(path: Path) -> None:
    layer = layer_of(path)
    if layer is None:
        return
    for line, target in imported_layers(path):
        if target in ALLOWED:
            assert target in ALLOWED[layer], f"{path.relative_to(PACKAGE.parent)}:{line}: {layer} must not import {target}"


def test_guard_catches_a_violation(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from nlap_local.sim import world\n")
    assert imported_layers(bad) == [(2, "sim")]


def heavy_modules_after_importing(names: list[str]) -> list[str]:
    """Import `names` in a fresh interpreter and list the heavy libraries that came with them."""
    script = (
        "import importlib, json, sys\n"
        f"for name in {names!r}: importlib.import_module(name)\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120)
    loaded: list[str] = json.loads(result.stdout)
    return loaded


def test_light_modules_import_no_heavy_library() -> None:
    present = [m for m in LIGHT if (PACKAGE.parent / (m.replace(".", "/") + ".py")).exists()
               or (PACKAGE.parent / m.replace(".", "/") / "__init__.py").exists()]
    assert len(present) >= 12
    assert heavy_modules_after_importing(present) == []


def test_every_cli_module_is_light() -> None:
    """`nlap --help` must not pay for PyBullet or a model runtime: heavy imports belong inside commands."""
    names = [f"nlap_local.cli.{p.stem}" for p in (PACKAGE / "cli").glob("*.py") if p.stem != "__init__"]
    assert heavy_modules_after_importing(names) == []
