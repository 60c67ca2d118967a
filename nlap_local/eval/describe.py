"""Describe an episode from (bench, task, level, seed), and the golden description files that pin the text down."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from nlap_local.eval.benches import check_level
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
                  noise_seed: int | None = None, bench: str = "kit",
                  options: dict[str, object] | None = None) -> Described:
    """Open and describe one episode of `bench`; `level` None is the task's first level.

    Names and options are checked before the simulator starts.
    """
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception import describer_spec

    made = describer_spec(describer, options).make()
    source = get_bench(bench)
    task_id = source.canonical(task)
    level = level.upper() if level else source.levels(task_id)[0]
    check_level(source, task_id, level)
    with source.open(task_id, level, seed) as episode:
        privileged = episode.privileged if made.needs_privileged else None
        description = made.describe(episode.view, seed if noise_seed is None else noise_seed, privileged)
    return Described(task_id, level, seed, description)


def golden_cases() -> list[tuple[str, str, int]]:
    """(task, level, seed) of every golden file: two seeds of every kit task at its first level."""
    from nlap_local.eval.benches import get_bench

    kit = get_bench("kit")
    return [(t, kit.levels(t)[0], s) for t in kit.task_ids() for s in GOLDEN_SEEDS]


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
    """`python -m nlap_local.eval.describe [FOLDER]`: regenerate the golden descriptions."""
    args = sys.argv[1:] if argv is None else argv
    written = regenerate(Path(args[0]) if args else GOLDEN_DIR)
    print(f"wrote {len(written)} golden descriptions to {written[0].parent}")


if __name__ == "__main__":
    main()
