"""The original VIMA-Bench through its worker: a missing environment, a dying worker, and its own oracle."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from nlap_local.vimabench.client import INSTALL, PYTHON_ENV, VimaBenchError, Worker, vimabench_python
from nlap_local.vimabench.oracle import run_oracle, table


def test_a_missing_environment_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(PYTHON_ENV, str(tmp_path / "no-python"))
    with pytest.raises(VimaBenchError, match="not installed") as missing:
        vimabench_python()
    assert missing.value.hint is not None and INSTALL in missing.value.hint


def test_a_worker_that_cannot_start_the_original_reports_its_last_words() -> None:
    # the kit's own Python has no vima_bench: the worker dies on import, and says so
    with pytest.raises(VimaBenchError, match=r"(?s)worker exited \(code 1\).*No module named 'vima_bench'"):
        Worker(Path(sys.executable))


@pytest.fixture(scope="module")
def worker():  # type: ignore[no-untyped-def]
    try:
        python = vimabench_python()
    except VimaBenchError:
        pytest.skip(f"the original VIMA-Bench is not installed: `{INSTALL}`")
    with Worker(python) as running:
        yield running


def test_the_original_evaluates_the_tasks_at_their_levels(worker: Worker) -> None:
    at = worker.call("partitions")
    assert len(at["L1"]) == 13 and "visual_manipulation" in at["L1"] and "follow_motion" not in at["L1"]
    assert sorted(at["L4"]) == ["follow_motion", "novel_adj_and_noun", "same_texture", "sweep_without_touching"]
    assert worker.numpy is not None and worker.numpy.startswith("1.")  # its own numpy, not the kit's


def test_its_oracle_solves_an_episode_and_a_refusal_leaves_the_worker_serving(worker: Worker) -> None:
    runs = run_oracle(worker, ["visual_manipulation", "rotate"], ["L1"], [0, 1])
    assert [(e.task, e.seed, e.success, e.steps) for e, _ in runs] == [
        ("rotate", 0, True, 1), ("rotate", 1, True, 1), ("visual_manipulation", 0, True, 1),
        ("visual_manipulation", 1, True, 1)]
    assert "| all | | 4/4 |" in table(runs)
    with pytest.raises(VimaBenchError, match="does not evaluate follow_motion at L1"):
        worker.call("oracle", task="follow_motion", level="L1", seed=0)
    (again, _), = run_oracle(worker, ["rotate"], ["L1"], [0])
    assert again == runs[0][0]  # the same seed, the same episode and outcome
