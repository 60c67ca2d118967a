"""Import hygiene: the backends package is light, imports no other layer, and missing extras say what to install."""

from __future__ import annotations

import ast
import builtins
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import nlap_local.backends
from nlap_local.backends.catalog import ModelEntry
from nlap_local.core.errors import MissingExtraError

PACKAGE = Path(nlap_local.backends.__file__).parent
FORBIDDEN_LAYERS = ("nlap_local.sim", "nlap_local.tasks", "nlap_local.perception", "nlap_local.policy",
                    "nlap_local.eval", "nlap_local.cli")
HEAVY = ("torch", "transformers", "llama_cpp", "llguidance", "numpy", "jsonschema")


def test_importing_the_package_and_protocol_loads_no_heavy_library() -> None:
    code = ("import sys, nlap_local.backends, nlap_local.backends.protocol, nlap_local.backends.constraint, "
            "nlap_local.backends.openai_http, nlap_local.backends.factory, nlap_local.backends.ids, "
            "nlap_local.backends.capabilities, nlap_local.backends.check, nlap_local.backends.check_report; "
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.name)
def test_backends_import_only_core_and_themselves(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
    bad = [n for n in names if n.startswith(FORBIDDEN_LAYERS)]
    assert not bad, f"{path.name} imports {bad}"
    assert len(path.read_text(encoding="utf-8").splitlines()) < 400


@pytest.fixture
def block_import(monkeypatch: pytest.MonkeyPatch) -> Any:
    """Makes `import <name>` fail as it does where the package is not installed."""
    real = builtins.__import__

    def blocked(*names: str) -> None:
        def fake(name: str, *args: Any, **kwargs: Any) -> Any:
            if name.split(".")[0] in names:
                raise ImportError(f"No module named {name!r}", name=name)
            return real(name, *args, **kwargs)

        monkeypatch.setattr(builtins, "__import__", fake)

    return blocked


@pytest.mark.parametrize("module, extra", [("llama_cpp", "llama"), ("torch", "hf"), ("llguidance", "llama")])
def test_missing_extra_names_what_to_install(default_model: ModelEntry, block_import: Any, module: str,
                                             extra: str) -> None:
    entry = default_model  # the file is checked before any library is imported
    block_import(module)
    from nlap_local.backends.hf import TransformersBackend
    from nlap_local.backends.llamacpp import LlamaCppBackend

    load = TransformersBackend.from_entry if module == "torch" else LlamaCppBackend.from_entry
    with pytest.raises(MissingExtraError) as caught:
        load(entry)
    assert caught.value.extra == extra
    assert f"pip install 'nlap-local[{extra}]'" in str(caught.value)
