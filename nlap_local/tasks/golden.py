"""The task golden file: each task's version and its whole sampled episodes for fixed seeds (`make golden`)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

GOLDEN_SEEDS = (0, 1)
DIGITS = 6  # poses are rounded so that the file reads well; a change below a micrometre is not an episode change


def _rounded(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, DIGITS)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    return value


def episode_dict(task_id: str, level: str, seed: int) -> dict[str, Any]:
    """Everything an episode is made of: objects with poses, sizes and scales, the prompt and its assets,
    goals with their targets and tolerances, distractors and the task's parameters."""
    from nlap_local.tasks import get_task

    result: dict[str, Any] = _rounded(asdict(get_task(task_id).sample(seed, level)))
    return result


def golden(seeds: Sequence[int] = GOLDEN_SEEDS) -> dict[str, Any]:
    """{task: {"version": N, "episodes": {"L1/seed0": {...}, ...}}} for every task at every level."""
    from nlap_local.tasks import TASKS, get_task

    out: dict[str, Any] = {}
    for task_id in TASKS:
        task = get_task(task_id)
        out[task_id] = {"version": task.version, "episodes": {
            f"{level}/seed{seed}": episode_dict(task_id, level, seed) for level in task.levels for seed in seeds}}
    return out


def problems(stored: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """What differs between a golden file and today's episodes, each with what to do about it."""
    out = []
    for task_id, now in current.items():
        then = stored.get(task_id)
        if then is None:
            out.append(f"{task_id}: not in the golden file; run `make golden` and review the diff")
            continue
        keys = sorted(set(now["episodes"]) | set(then["episodes"]))
        changed = [k for k in keys if now["episodes"].get(k) != then["episodes"].get(k)]
        if changed and now["version"] == then["version"]:
            out.append(f"{task_id}: episodes {', '.join(changed)} changed but its version is still "
                       f"{now['version']}: bump the task's `version`, then run `make golden`")
        elif now["version"] != then["version"]:
            out.append(f"{task_id}: version {then['version']} -> {now['version']}: run `make golden` to record "
                       "its episodes, and review the diff")
    out += [f"{task_id}: in the golden file but not a task any more; run `make golden`"
            for task_id in stored if task_id not in current]
    return out


def write(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(golden(), indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> None:
    """Rewrite the golden file; review `git diff` before committing it."""
    parser = argparse.ArgumentParser(prog="python -m nlap_local.tasks.golden", description=(
        "Write every task's version and its sampled episodes (seeds "
        f"{', '.join(map(str, GOLDEN_SEEDS))} at each level) to a JSON golden file."))
    parser.add_argument("path", type=Path)
    print(f"wrote {write(parser.parse_args(argv).path)}")


if __name__ == "__main__":
    main()
