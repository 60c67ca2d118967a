"""A probe at every free object's described centre, mapped onto the table as the planner maps, picks it."""

from __future__ import annotations

import pytest

from nlap_local.benchmarks.pick_probe import ProbeTally, main, probe_episode
from nlap_local.tasks import TASK_IDS, get_task

HOLLOW = ("ring", "letter G", "letter V", "letter E", "L-shaped block")  # centroids in a hole or a gap


def test_every_described_centre_picks_its_object_rings_and_letters_included() -> None:
    """What the hull fix is for: before it, 22 of these 131 picks fell through a hole to the table."""
    tally = ProbeTally()
    for task_id in TASK_IDS:
        level = get_task(task_id).levels[0]
        for seed in range(3):
            probe_episode(task_id, level, seed, ["0"], tally)
    assert all(tally.shapes[shape] >= 5 for shape in HOLLOW), tally.shapes
    assert tally.hits["0"] == tally.objects, tally.misses


def test_the_command_prints_a_row_per_height(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--seeds", "1", "--heights", "0,centroid"])
    out = capsys.readouterr().out
    assert "| 0 | " in out and "| centroid | " in out and "free objects:" in out


def test_a_bad_height_is_refused_before_any_episode_runs(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--heights", "zero"])
    assert exc.value.code == 2 and "'zero' is neither a height" in capsys.readouterr().err
