"""The failure sites of nlap_local/tasks: every line where an episode's check decides that it failed."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Site:
    """One place a failing verdict is made: its file, line, function and kind."""

    path: str
    line: int
    function: str
    kind: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line} ({self.function}: {self.kind})"


def _is_violated_latch(node: ast.Assign) -> bool:
    return any(isinstance(t, ast.Subscript) and isinstance(t.slice, ast.Constant) and t.slice.value == "violated"
               for t in node.targets)


def _is_text(node: ast.expr) -> bool:
    return isinstance(node, ast.JoinedStr) or (isinstance(node, ast.Constant) and isinstance(node.value, str))


def failure_sites(root: Path) -> list[Site]:
    """Every `StepResult(..., True, ...)` (failure), every `reason = "<text>"`, every constraint latch
    (`...["violated"] = ...`) and every text returned by a reason function (annotated `-> str | None`)."""
    found: dict[tuple[str, int], Site] = {}  # a nested function's site replaces its enclosing function's
    for path in sorted(root.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for fn in (n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)):
            returns_reason = fn.returns is not None and "str | None" in ast.unparse(fn.returns)
            for node in ast.walk(fn):
                kind = None
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "StepResult" \
                        and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) and node.args[1].value is True:
                    kind = "failing StepResult"
                elif isinstance(node, ast.Assign) and _is_text(node.value) \
                        and any(isinstance(t, ast.Name) and t.id == "reason" for t in node.targets):
                    kind = "failure reason"
                elif isinstance(node, ast.Assign) and _is_violated_latch(node):
                    kind = "constraint latch"
                elif returns_reason and isinstance(node, ast.Return) and node.value is not None and _is_text(node.value):
                    kind = "returned reason"
                if kind:
                    found[(path.as_posix(), node.lineno)] = Site(path.as_posix(), node.lineno, fn.name, kind)
    return [found[key] for key in sorted(found)]
