"""Architecture guard: light imports stay light, imports follow the layer arrows of ARCHITECTURE.md, no cycles."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "nlap_local"
HEAVY = ("pybullet", "torch", "transformers", "llama_cpp", "llguidance")

# core <- env <- sim <- tasks <- perception <- policy <- eval <- benchmarks <- cli; core <- backends (policy
# receives a Backend, and the vlm describer asks one about pictures). env is the agent/benchmark line: every
# layer above it may name its types.
BELOW_POLICY = {"core", "env", "sim", "tasks", "perception", "backends", "policy"}
ALLOWED = {
    "core": {"core"},
    "env": {"core", "env"},
    "sim": {"core", "env", "sim"},
    "tasks": {"core", "env", "sim", "tasks"},
    "perception": {"core", "env", "sim", "tasks", "perception", "backends"},
    "backends": {"core", "backends"},
    "policy": BELOW_POLICY,
    # the original VIMA-Bench, reached through a worker process; the task ids' public facts and the vocabulary
    # come from the re-creation's tables
    "vimabench": {"core", "env", "sim", "tasks", "vimabench"},
    "eval": BELOW_POLICY | {"eval", "vimabench"},
    "benchmarks": BELOW_POLICY | {"eval", "vimabench", "benchmarks"},
    "cli": BELOW_POLICY | {"eval", "vimabench", "benchmarks", "cli"},
}
# Modules a user or a planner test imports without wanting the simulator or a model runtime.
LIGHT = [
    "nlap_local", "nlap_local.core", "nlap_local.sim", "nlap_local.tasks", "nlap_local.perception",
    "nlap_local.backends", "nlap_local.policy", "nlap_local.eval", "nlap_local.cli",
    "nlap_local.backends.catalog", "nlap_local.backends.fetch", "nlap_local.backends.gguf_header",
    "nlap_local.tasks.spec", "nlap_local.perception.description", "nlap_local.sim.vocab",
    "nlap_local.backends.protocol", "nlap_local.backends.constraint", "nlap_local.backends.factory",
    "nlap_local.perception.space", "nlap_local.tasks.pools", "nlap_local.policy.schema",
    "nlap_local.eval.store", "nlap_local.eval.stats", "nlap_local.eval.paper", "nlap_local.eval.figure_data",
    "nlap_local.env", "nlap_local.env.actions", "nlap_local.env.view", "nlap_local.env.privileged",
    "nlap_local.env.source", "nlap_local.benchmarks", "nlap_local.eval.benches", "nlap_local.vimabench.client",
    "nlap_local.vimabench.oracle", "nlap_local.vimabench.bench", "nlap_local.vimabench.episode",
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


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(paths: list[Path], root: Path = PACKAGE.parent) -> dict[str, set[str]]:
    """Module -> the package modules it imports: at the top, inside functions and under TYPE_CHECKING alike
    (a `from package import name` counts for the package and, where it is a module, for package.name)."""
    names = {module_name(p, root): p for p in paths}
    graph: dict[str, set[str]] = {}
    for name, path in names.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                targets |= {node.module, *(f"{node.module}.{alias.name}" for alias in node.names)}
        graph[name] = {t for t in targets if t in names and t != name}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    cycles.append(sorted(group))
    return cycles


def test_no_module_imports_form_a_cycle() -> None:
    cycles = import_cycles(import_graph(modules()))
    assert cycles == [], "modules that import each other (directly or around a loop): " + "; ".join(
        " <-> ".join(group) for group in cycles)


def test_cycle_guard_catches_a_cycle(tmp_path: Path) -> None:
    pkg = tmp_path / "nlap_local"
    (pkg / "sim").mkdir(parents=True)
    (pkg / "sim" / "__init__.py").write_text("")
    (pkg / "sim" / "a.py").write_text("from nlap_local.sim.b import f\n")
    (pkg / "sim" / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from nlap_local.sim import c\n")
    (pkg / "sim" / "c.py").write_text("def g():\n    import nlap_local.sim.a\n")
    graph = import_graph(sorted(pkg.rglob("*.py")), root=tmp_path)
    assert import_cycles(graph) == [["nlap_local.sim.a", "nlap_local.sim.b", "nlap_local.sim.c"]]


def test_pybullet_is_imported_only_through_sim_bullet() -> None:
    """Its C module prints a build-time banner on import; `nlap_local.sim.bullet` keeps it off the terminal. The
    original VIMA-Bench's worker imports it in that environment's process, whose stdout it redirects itself."""
    direct = []
    for path in modules():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            if any(n.split(".")[0] == "pybullet" for n in names):
                direct.append(str(path.relative_to(PACKAGE.parent)))
    assert set(direct) == {"nlap_local/sim/bullet.py", "nlap_local/vimabench/worker.py"}


# ------------------------------------------------------------------------------------- the agent/benchmark line

# What only the benchmark knows: its tasks, its privileged access and the simulator's internals. An agent (a
# policy, a describer that works from the view) reaches none of it; the simulator's vocabulary and camera
# geometry are facts every agent may know.
BENCHMARK_SIDE = ("nlap_local.tasks", "nlap_local.env.privileged", "nlap_local.perception.ground_truth",
                  "nlap_local.sim")
AGENT_MAY_KNOW = ("nlap_local.sim.vocab", "nlap_local.sim.camera")
# Describers handed the privileged side by name: ground truth reads it, and the protocol and the noise wrapper
# pass it on (the type only, under TYPE_CHECKING).
PRIVILEGED_DESCRIBER = "perception/ground_truth.py"
PASSES_PRIVILEGED_ON = {"perception/__init__.py", "perception/base.py", "perception/noisy.py"}


def type_checking_lines(tree: ast.AST) -> set[int]:
    """The lines of imports inside `if TYPE_CHECKING:` blocks (names for annotations, nothing at run time)."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for inner in node.body:
                lines |= {n.lineno for n in ast.walk(inner) if isinstance(n, ast.Import | ast.ImportFrom)}
    return lines


def benchmark_imports(path: Path) -> list[tuple[int, str, bool]]:
    """(line, module, type-only) for every import of the benchmark's side in the file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    typing_only = type_checking_lines(tree)
    found = []
    for node in ast.walk(tree):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
            [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
        for name in names:
            known = name in AGENT_MAY_KNOW or any(name.startswith(m + ".") for m in AGENT_MAY_KNOW)
            if not known and any(name == m or name.startswith(m + ".") for m in BENCHMARK_SIDE):
                found.append((node.lineno, name, node.lineno in typing_only))
    return found


AGENT_MODULES = [p for p in modules() if layer_of(p) in ("policy", "perception")]


@pytest.mark.parametrize("path", AGENT_MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_the_agent_side_imports_nothing_only_the_benchmark_knows(path: Path) -> None:
    where = str(path.relative_to(PACKAGE))
    if where == PRIVILEGED_DESCRIBER:
        return
    for line, name, type_only in benchmark_imports(path):
        passes_on = type_only and name == "nlap_local.env.privileged" and where in PASSES_PRIVILEGED_ON
        assert passes_on, f"nlap_local/{where}:{line}: an agent-side module must not import {name}"


def test_the_agent_side_guard_catches_a_violation(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from typing import TYPE_CHECKING\nfrom nlap_local.sim.vocab import SHAPES\n"
                   "from nlap_local.tasks.episode import Episode\n"
                   "if TYPE_CHECKING:\n    from nlap_local.env.privileged import Privileged\n"
                   "def f():\n    import nlap_local.sim.world\n")
    assert benchmark_imports(bad) == [(3, "nlap_local.tasks.episode", False),
                                      (5, "nlap_local.env.privileged", True), (7, "nlap_local.sim.world", False)]
