"""The mutation run's own rules: what it mutates exists, keys are stable, the sample is seeded, the score."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.mutation.run import (
    ROOT,
    FileResult,
    Mutant,
    apply_equivalent,
    in_scope,
    load_equivalent,
    load_targets,
    qualname,
    sample,
    score,
    stable_keys,
    tally,
)

GROUPS, TARGETS = load_targets()


def _functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    names |= {f"{c.name}.{n.name}" for c in tree.body if isinstance(c, ast.ClassDef)
              for n in c.body if isinstance(n, ast.FunctionDef)}
    return names


@pytest.mark.parametrize("target", TARGETS, ids=lambda t: t.path)
def test_every_target_file_test_and_function_exists(target) -> None:
    """A renamed function or test file would silently leave its mutants out (or untested)."""
    assert (ROOT / target.path).is_file()
    assert target.tests
    for test in (*target.tests, *target.deselect):
        path, _, name = test.partition("::")
        name = name.partition("[")[0]
        assert (ROOT / path).is_file(), test
        assert not name or name in _functions(ROOT / path), test
    assert set(target.functions) <= _functions(ROOT / target.path)


def test_each_file_is_mutated_once() -> None:
    paths = [t.path for t in TARGETS]
    assert len(paths) == len(set(paths))


def test_every_equivalent_entry_names_a_target_and_gives_a_reason() -> None:
    equivalent = load_equivalent()
    assert {path for path, _ in equivalent} <= {t.path for t in TARGETS}
    assert all(reason.strip() for reason in equivalent.values())


def test_a_missing_reason_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "equivalent.toml"
    path.write_text('[[equivalent]]\nfile = "a.py"\nmutant = "f: a -> b"\nreason = " "\n')
    with pytest.raises(ValueError, match="gives no reason"):
        load_equivalent(path)


def test_qualname_reads_mutmut_names() -> None:
    assert qualname("nlap_local.tasks.base.xǁTaskǁevaluate__mutmut_3") == "Task.evaluate"
    assert qualname("nlap_local.tasks.goals.x_in_workspace__mutmut_12") == "in_workspace"
    assert qualname("nlap_local.tasks.goals.x__count__mutmut_1") == "_count"


def test_scope_is_the_listed_functions_or_all() -> None:
    base = next(t for t in TARGETS if t.path == "nlap_local/tasks/base.py")
    assert in_scope(base, "nlap_local.tasks.base.xǁTaskǁevaluate__mutmut_1")
    assert not in_scope(base, "nlap_local.tasks.base.xǁDrawǁchoice__mutmut_1")
    parse = next(t for t in TARGETS if t.path == "nlap_local/policy/parse.py")
    assert in_scope(parse, "nlap_local.policy.parse.x_loads_finite__mutmut_1")


DIFF = """--- a.py
+++ a.py
@@ -1,3 +1,3 @@
 def f(x):
-    return x < 1
+    return x <= 1
"""


def test_keys_name_the_function_and_the_changed_lines_and_number_repeats() -> None:
    twice = [("f", DIFF), ("f", DIFF), ("g", DIFF)]
    assert stable_keys(twice) == ["f: return x < 1 -> return x <= 1", "f: return x < 1 -> return x <= 1 #2",
                                  "g: return x < 1 -> return x <= 1"]


def test_the_sample_is_seeded_and_drawn_over_all_files() -> None:
    names = {"a.py": [f"a{i}" for i in range(30)], "b.py": [f"b{i}" for i in range(30)]}
    first, again, other = sample(names, 10, seed=1), sample(names, 10, seed=1), sample(names, 10, seed=2)
    assert first == again != other
    assert sum(len(v) for v in first.values()) == 10
    assert sum(len(v) for v in sample(names, 100, seed=1).values()) == 60
    one = sample(names, 5, seed=3, files=1)
    assert len(one) == 1 and len(next(iter(one.values()))) == 5


def _result(*verdicts: str) -> FileResult:
    return FileResult("a.py", "plan", [Mutant(f"m{i}", "f", f"f: k{i}", v) for i, v in enumerate(verdicts)])


def test_the_score_leaves_equivalent_mutants_out_and_counts_timeouts_as_killed() -> None:
    result = _result("killed", "timed out", "survived", "survived")
    stale = apply_equivalent([result], {("a.py", "f: k2"): "same value", ("a.py", "f: k9"): "gone",
                                        ("a.py", "f: k0"): "a test kills it now"})
    counts = tally(result.mutants)
    assert counts == {"killed": 1, "timed out": 1, "survived": 1, "equivalent": 1, "not run": 0}
    assert score(counts) == pytest.approx(2 / 3)
    assert stale == [("a.py", "f: k0"), ("a.py", "f: k9")]


def test_stale_entries_are_only_judged_on_files_that_ran_completely() -> None:
    result = _result("killed", "not run")
    assert apply_equivalent([result], {("a.py", "f: k9"): "gone"}) == []
    assert score(tally(result.mutants)) == 1.0
    assert score(tally(_result("not run").mutants)) is None


def test_the_benchmarks_section_replaces_only_itself(tmp_path: Path) -> None:
    from tests.mutation.run import write_section

    path = tmp_path / "B.md"
    path.write_text("# Benchmarks\n\n## `nlap bench sim`\n\nsim table\n")
    write_section(path, "## `make mutation`\n\nfirst\n")
    assert path.read_text() == "# Benchmarks\n\n## `nlap bench sim`\n\nsim table\n\n## `make mutation`\n\nfirst\n"
    path.write_text(path.read_text() + "\n## `nlap bench fuzz`\n\nfuzz table\n")
    write_section(path, "## `make mutation`\n\nsecond\n")
    assert path.read_text() == ("# Benchmarks\n\n## `nlap bench sim`\n\nsim table\n\n## `make mutation`\n\nsecond\n"
                                "\n## `nlap bench fuzz`\n\nfuzz table\n")


def test_a_torn_verdict_file_is_started_again(tmp_path: Path) -> None:
    from tests.mutation.run import Target, _repair

    target = Target("pkg/mod.py", "plan", ("tests/t.py",))
    (tmp_path / "pkg").mkdir()
    meta, mutated = tmp_path / "pkg" / "mod.py.meta", tmp_path / "pkg" / "mod.py"
    mutated.write_text("x = 1\n")
    meta.write_text('{"exit_code_by_key": {}}')
    _repair(tmp_path, target)
    assert meta.exists() and mutated.exists()
    meta.write_text('{"exit_code_by_key": {"a": 1')  # killed mid-write
    _repair(tmp_path, target)
    assert not meta.exists() and not mutated.exists()
    _repair(tmp_path, target)  # nothing there: nothing to do


def test_the_command_line_keeps_files_and_the_sample_apart() -> None:
    from tests.mutation.run import parser

    ci = parser().parse_args(["--sample", "30", "--files", "3", "--seed", "7"])
    assert (ci.files, ci.sample, ci.sample_files, ci.seed) == ([], 30, 3, 7)
    one = parser().parse_args(["nlap_local/policy/parse.py", "--sample", "5"])
    assert (one.files, one.sample, one.sample_files) == (["nlap_local/policy/parse.py"], 5, None)
