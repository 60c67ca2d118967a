"""The original VIMA-Bench's own oracle over seeds, through the worker: `python -m nlap_local.vimabench.oracle`."""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict

from nlap_local.env.source import OracleEpisode
from nlap_local.vimabench.client import Worker

LEVELS = ("L1", "L2", "L3", "L4")


def run_oracle(worker: Worker, tasks: Sequence[str] | None, levels: Sequence[str], seeds: Sequence[int],
               on_episode: Callable[[OracleEpisode, float], None] | None = None) -> list[tuple[OracleEpisode, float]]:
    """(episode, seconds) for every task the original evaluates at each level (of `tasks`, or all) and seed."""
    at = worker.call("partitions")
    out = []
    for level in levels:
        for task in at[level]:
            if tasks is not None and task not in tasks:
                continue
            for seed in seeds:
                done = worker.call("oracle", task=task, level=level, seed=seed)
                episode = OracleEpisode(task, level, seed, done["success"], done["steps"], done["reason"])
                out.append((episode, done["seconds"]))
                if on_episode:
                    on_episode(episode, done["seconds"])
    return out


def table(runs: list[tuple[OracleEpisode, float]]) -> str:
    """Markdown: per task and level, success, mean steps and the median seconds per episode."""
    groups: dict[tuple[str, str], list[tuple[OracleEpisode, float]]] = {}
    for episode, seconds in runs:
        groups.setdefault((episode.task, episode.level), []).append((episode, seconds))
    lines = ["| task | level | success | steps (mean) | s / episode (median) | failures |", "| --- | --- | --- | --- | --- | --- |"]
    for (task, level), rows in groups.items():
        won = sum(e.success for e, _ in rows)
        failed = sorted({f"seed {e.seed}: {e.reason}" for e, _ in rows if not e.success})
        lines.append(f"| {task} | {level} | {won}/{len(rows)} | {statistics.mean(e.steps for e, _ in rows):.1f} | "
                     f"{statistics.median(s for _, s in rows):.2f} | {'; '.join(failed[:3])} |")
    won = sum(e.success for e, _ in runs)
    lines.append(f"| all | | {won}/{len(runs)} | | {statistics.median(s for _, s in runs):.2f} | |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", default="all", help="comma-separated task ids, or all")
    parser.add_argument("--levels", default="L1", help="comma-separated levels (L1 placement ... L4 novel task)")
    parser.add_argument("--seeds", type=int, default=20, help="seeds FIRST .. FIRST + N - 1")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="one JSON document on stdout")
    args = parser.parse_args(argv)
    levels = [level.strip().upper() for level in args.levels.split(",")]
    unknown = [level for level in levels if level not in LEVELS]
    if unknown:
        parser.error(f"unknown level(s) {unknown}; choose from {', '.join(LEVELS)}")
    tasks = None if args.tasks == "all" else [t.strip() for t in args.tasks.split(",")]

    def progress(episode: OracleEpisode, seconds: float) -> None:
        print(f"{episode.task} {episode.level} seed {episode.seed}: {episode.reason} ({episode.steps} steps, "
              f"{seconds:.1f} s)", file=sys.stderr)

    with Worker() as worker:
        runs = run_oracle(worker, tasks, levels, range(args.first_seed, args.first_seed + args.seeds), progress)
    if args.json:
        print(json.dumps({"episodes": [{**asdict(e), "seconds": s} for e, s in runs]}))
    else:
        print(table(runs))


if __name__ == "__main__":
    from nlap_local.core.errors import NlapError

    try:
        main()
    except NlapError as exc:
        sys.exit(f"error: {exc.message}" + (f" {exc.hint}" if exc.hint else ""))
