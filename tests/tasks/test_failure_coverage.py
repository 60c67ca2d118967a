"""Conformance rule: the failing-verdict tests reach every failure site of the task checks (measured with coverage)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .failure_sites import failure_sites

ROOT = Path(__file__).resolve().parents[2]
TASKS = ROOT / "nlap_local" / "tasks"
FAILURE_TESTS = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "tests" / "tasks").glob("test_failures_*.py"))

SAMPLE = '''
def evaluate(state):
    reason = None
    if state.bad:
        reason = "it went wrong"
    if reason:
        return StepResult(False, True, reason, 1)
    return StepResult(True, False, "fine", 1)


def violation(poses) -> str | None:
    if poses:
        return f"{poses[0]} is off"
    return None


def watch(episode):
    episode.extra["violated"] = True
'''


def test_the_site_finder_finds_each_kind(tmp_path: Path) -> None:
    (tmp_path / "sample.py").write_text(SAMPLE)
    found = {(s.line, s.kind) for s in failure_sites(tmp_path)}
    assert found == {(5, "failure reason"), (7, "failing StepResult"), (13, "returned reason"), (18, "constraint latch")}


def test_the_task_modules_have_failure_sites_in_every_shared_rule() -> None:
    files = {Path(s.path).name for s in failure_sites(TASKS)}
    assert {"base.py", "goals.py", "episode.py", "sweeping.py", "manipulate_old_neighbor.py",
            "pick_in_order_then_restore.py"} <= files


@pytest.mark.slow
def test_the_failing_verdict_tests_reach_every_failure_site(tmp_path: Path) -> None:
    assert len(FAILURE_TESTS) >= 5, FAILURE_TESTS
    data = tmp_path / "coverage"
    run = subprocess.run([sys.executable, "-m", "coverage", "run", f"--data-file={data}", "--branch",
                          f"--source={TASKS}", "-m", "pytest", "-q", "-p", "no:cacheprovider", *FAILURE_TESTS],
                         cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    import coverage

    measured = coverage.CoverageData(basename=str(data))
    measured.read()
    executed = {Path(f).resolve(): set(measured.lines(f) or ()) for f in measured.measured_files()}
    missed = [s for s in failure_sites(TASKS) if s.line not in executed.get((ROOT / s.path).resolve(), set())]
    assert not missed, "failure sites no failing-verdict test reaches:\n" + "\n".join(map(str, missed))
