"""Golden descriptions: two seeds of every task, byte for byte (regenerate with scripts/regen-descriptions)."""

from __future__ import annotations

from pathlib import Path

import pytest

from nlap_local.eval.describe import GOLDEN_SEEDS, golden_cases, golden_name, golden_text, regenerate
from nlap_local.tasks import TASK_IDS

FOLDER = Path(__file__).resolve().parents[2] / "fixtures" / "descriptions"


def test_the_golden_set_covers_two_seeds_of_every_task() -> None:
    cases = golden_cases()
    assert {t for t, _, _ in cases} == set(TASK_IDS) and len(cases) == 2 * len(TASK_IDS)
    assert {s for _, _, s in cases} == set(GOLDEN_SEEDS)
    assert sorted(p.name for p in FOLDER.glob("*.txt")) == sorted(golden_name(*c) for c in cases)


@pytest.mark.parametrize("task, level, seed", golden_cases(), ids=lambda v: str(v))
def test_description_matches_its_golden_file(task: str, level: str, seed: int) -> None:
    expected = (FOLDER / golden_name(task, level, seed)).read_text(encoding="utf-8")
    assert golden_text(task, level, seed) == expected, (
        f"{golden_name(task, level, seed)} changed: run scripts/regen-descriptions and review the diff")


def test_regenerate_writes_the_same_files_and_removes_stale_ones(tmp_path: Path) -> None:
    (tmp_path / "stale.txt").write_text("old")
    written = regenerate(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)
    for path in written[:4]:
        assert path.read_text(encoding="utf-8") == (FOLDER / path.name).read_text(encoding="utf-8")
