"""Describe an episode from (task, level, seed), and the golden description files that pin the text down."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from nlap_local.perception.description import EpisodeDescription

GOLDEN_SEEDS = (0, 1)
GOLDEN_DIR = Path("fixtures/descriptions")


@dataclass(frozen=True)
class Described:
    """One episode's description with where it came from."""

    task: str
    level: str
    seed: int
    description: EpisodeDescription


def describe_seed(task: str, seed: int, level: str | None = None, describer: str = "ground_truth", *,
                  noise_seed: int | None = None, **options: object) -> Described:
    """Sample, build and describe one episode; `level` None is the task's first level.

    Names and options are checked before the simulator starts.
    """
    from nlap_local.perception import describer as make
    from nlap_local.tasks import get_task
    from nlap_local.tasks.pools import check_level

    made = make(describer, **options)
    chosen = get_task(task)
    level = level.upper() if level else chosen.levels[0]
    check_level(chosen.id, level, chosen.levels)
    spec = chosen.sample(seed, level)
    with chosen.build(spec) as episode:
        return Described(chosen.id, level, seed, made.describe(episode, seed if noise_seed is None else noise_seed))


def golden_cases() -> list[tuple[str, str, int]]:
    """(task, level, seed) of every golden file: two seeds of every task at its first level."""
    from nlap_local.tasks import TASK_IDS, get_task

    return [(t, get_task(t).levels[0], s) for t in TASK_IDS for s in GOLDEN_SEEDS]


def golden_name(task: str, level: str, seed: int) -> str:
    return f"{task}-{level}-seed{seed}.txt"


def golden_text(task: str, level: str, seed: int) -> str:
    """The file content: the planner's text exactly, with a final newline."""
    return describe_seed(task, seed, level).description.to_text() + "\n"


def regenerate(folder: Path = GOLDEN_DIR) -> list[Path]:
    """Rewrite every golden file (and remove stale ones); returns the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for task, level, seed in golden_cases():
        path = folder / golden_name(task, level, seed)
        path.write_text(golden_text(task, level, seed), encoding="utf-8")
        written.append(path)
    for stale in set(folder.glob("*.txt")) - set(written):
        stale.unlink()
    return written


def main(argv: list[str] | None = None) -> None:
    """`python -m nlap_local.perception.golden [FOLDER]`: regenerate the golden descriptions."""
    args = sys.argv[1:] if argv is None else argv
    written = regenerate(Path(args[0]) if args else GOLDEN_DIR)
    print(f"wrote {len(written)} golden descriptions to {written[0].parent}")


if __name__ == "__main__":
    main()
