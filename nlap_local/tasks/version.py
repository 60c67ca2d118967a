"""What identifies a task's episodes and checks: its declared version and a hash of the code they run."""

from __future__ import annotations

import ast
import functools
import importlib.util
from pathlib import Path

from nlap_local.core.hashing import sha256_text

RUNTIME = "nlap_local.tasks.episode"  # applies each step and asks the task for its verdict


def _source(module: str) -> Path | None:
    """The module's .py file; None for a name that is not a module (`from a.b import some_function`)."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    return Path(spec.origin) if spec and spec.origin and spec.origin.endswith(".py") else None


def _top_level_imports(tree: ast.Module) -> set[str]:
    """Package modules imported at module level (not inside functions or `if TYPE_CHECKING:`)."""
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names |= {node.module, *(f"{node.module}.{alias.name}" for alias in node.names)}
    return {n for n in names if n.startswith("nlap_local.") and not n.endswith("__init__")}


def _without_docstrings(tree: ast.Module) -> ast.Module:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return tree


def normalized_code(source: str) -> str:
    """A module's code as an AST dump: comments, docstrings and layout do not count."""
    return ast.dump(_without_docstrings(ast.parse(source)), include_attributes=False)


@functools.lru_cache(maxsize=256)
def _module_code(module: str) -> tuple[str, frozenset[str]] | None:
    """A module's normalized code and the package modules it imports at module level."""
    path = _source(module)
    if path is None:
        return None
    source = path.read_text(encoding="utf-8")
    imports = frozenset(m for m in _top_level_imports(ast.parse(source)) if not _is_package(m))
    return normalized_code(source), imports


def _is_package(module: str) -> bool:
    path = _source(module)
    return path is not None and path.name == "__init__.py"


def code_modules(module: str) -> list[str]:
    """The task module and every package module its sampling and checks use: its module-level imports,
    followed transitively, plus the episode runtime's. The simulator's physics (imported when an episode
    is built) is not among them; records carry the git revision for that."""
    seen: set[str] = set()
    todo = [module, RUNTIME]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        code = _module_code(name)
        if code is None:
            continue
        seen.add(name)
        todo.extend(code[1])
    return sorted(seen)


def code_digest(codes: dict[str, str]) -> str:
    """12 hex digits over modules' normalized code, by module name."""
    return sha256_text("\n\n".join(f"{name}\n{codes[name]}" for name in sorted(codes)))[:12]


@functools.lru_cache(maxsize=64)
def code_hash(module: str) -> str:
    """The digest of `code_modules(module)`: an edit of a comment or a docstring leaves it unchanged, an
    edit of the shared success rules changes every task that uses them."""
    codes = {}
    for name in code_modules(module):
        code = _module_code(name)
        assert code is not None
        codes[name] = code[0]
    return code_digest(codes)
