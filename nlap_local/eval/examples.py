"""Regenerate the machine-made half of the in-context examples (description and plan) from fixed seeds."""

# The reasoning (reasoning.txt) is hand-written and never touched; episode.json is written from the real
# task generator, the real ground-truth describer and the oracle's plan in LLM space.

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nlap_local.policy.prompts import prompts_dir

FIRST_SEED = 100_000  # far from evaluation seeds (which start at 0), so no example is also a test episode
SEED_TRIES = 20


def generate(task_id: str, seed: int, level: str | None = None) -> dict[str, Any] | None:
    """The example record for one seed, or None when the oracle does not solve that episode."""
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.perfect import described_plan, oracle_plan, solves, truth_table
    from nlap_local.perception import describe

    kit = get_bench("kit")
    level = level or kit.levels(task_id)[0]
    with kit.open(task_id, level, seed) as episode:
        description = describe(episode.view, privileged=episode.privileged)
        plan = oracle_plan(episode.privileged, description, episode.view.facts.primitive)  # type: ignore[arg-type]
    if not plan.oracle_success:
        return None
    # Prefer the plan written from the described centres (what the reasoning can point at), if it works.
    described = described_plan(plan, description)
    source = "described" if solves(kit, task_id, level, seed, described.actions, description.id_to_segm) else "oracle"
    actions = described.actions if source == "described" else plan.actions
    return {"task": task_id, "level": level, "seed": seed, "describer": "ground_truth", "plan_source": source,
            "description": description.to_text(), "actions": list(actions),
            "matching": truth_table(description)}  # for our matching mode: which scene object each picture shows


def first_solved(task_id: str, start: int = FIRST_SEED) -> dict[str, Any]:
    """The example from the first seed at or after `start` whose described-centre plan works (else the
    first the oracle solves)."""
    fallback = None
    for seed in range(start, start + SEED_TRIES):
        record = generate(task_id, seed)
        if record is not None and record["plan_source"] == "described":
            return record
        fallback = fallback or record
    if fallback is not None:
        return fallback
    raise RuntimeError(f"the oracle solved no {task_id} episode in seeds {start}..{start + SEED_TRIES - 1}")


def path_of(task_id: str, root: Path | None = None) -> Path:
    return (root or prompts_dir()) / "examples" / task_id / "episode.json"


def write(record: dict[str, Any], root: Path | None = None) -> Path:
    """Store a record as episode.json (stable formatting, so a diff shows real changes)."""
    path = path_of(record["task"], root)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    return path


def stale(task_id: str, root: Path | None = None) -> list[str]:
    """Which fields of the stored example differ from a fresh generation with its stored seed."""
    stored = json.loads(path_of(task_id, root).read_text(encoding="utf-8"))
    fresh = generate(task_id, int(stored["seed"]), stored["level"])
    if fresh is None:
        return ["oracle no longer solves the stored seed"]
    return [k for k in fresh if fresh[k] != stored.get(k)]


def main(argv: Sequence[str] | None = None) -> None:
    from nlap_local.eval.benches import get_bench

    kit = get_bench("kit")

    parser = argparse.ArgumentParser(prog="python -m nlap_local.eval.examples", description=(
        "Rewrite prompts/examples/<task>/episode.json from the stored seed; reasoning.txt is left alone."))
    parser.add_argument("tasks", nargs="*", help="task ids (default: all 17)")
    parser.add_argument("--check", action="store_true", help="only report stored examples that are stale")
    args = parser.parse_args(argv)
    tasks = [kit.canonical(t) for t in args.tasks] or list(kit.task_ids())
    for task in tasks:
        if args.check:
            print(task, stale(task) or "up to date")
            continue
        existing = path_of(task)
        start = json.loads(existing.read_text())["seed"] if existing.is_file() else FIRST_SEED
        print(write(first_solved(task, start)), file=sys.stderr)


if __name__ == "__main__":
    main()
