"""The perfect-text ceiling table: per task and level, how often the oracle's plan, as text, succeeds."""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from nlap_local.eval.perfect import PLANS
from nlap_local.policy.nlap import PlannerConfig

CEILING = 0.97


@dataclass
class CeilingRow:
    """Perfect-text results of one task at one level, with the oracle's own successes beside them."""

    task: str
    level: str
    episodes: int = 0
    successes: int = 0
    oracle_successes: int = 0
    reasons: Counter[str] = field(default_factory=Counter)
    failed_seeds: list[int] = field(default_factory=list)

    @property
    def rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "level": self.level, "episodes": self.episodes, "successes": self.successes,
                "rate": round(self.rate, 4), "oracle_successes": self.oracle_successes,
                "reasons": dict(self.reasons), "failed_seeds": self.failed_seeds}


def run_row(task: str, level: str, seeds: Sequence[int], config: PlannerConfig | None = None,
            perfect: str = "oracle", describer: str = "ground_truth", bench: str = "kit") -> CeilingRow:
    """The perfect-text path (describe -> render -> scripted "LLM" -> parse -> map -> execute) over `seeds`."""
    from nlap_local.eval.rollout import run_episode

    row = CeilingRow(task, level)
    for seed in seeds:
        run = run_episode(task, level, seed, None, config or PlannerConfig(condition="zero_shot"),
                          perfect=perfect, describer=describer, bench=bench)
        row.episodes += 1
        row.oracle_successes += bool(run.oracle_success)
        invalid = run.result.completion.validation_error
        if invalid:  # a text the constraint refuses is no ceiling: a model could not have written it
            row.reasons[f"invalid: {invalid}"[:120]] += 1
            row.failed_seeds.append(seed)
        elif run.outcome.success:
            row.successes += 1
        else:
            row.reasons[f"{run.outcome.reason}: {run.outcome.detail}"[:120]] += 1
            row.failed_seeds.append(seed)
    return row


def main(argv: Sequence[str] | None = None) -> None:
    """Print the ceiling table (or one JSON document with --json)."""
    from nlap_local.eval.benches import BENCHES, get_bench

    parser = argparse.ArgumentParser(prog="python -m nlap_local.eval.ceiling", description=(
        "The perfect-text ceiling table: the oracle's plan written as model JSON, run through the planner."))
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--levels", default="L1")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--condition", default="zero_shot")
    parser.add_argument("--plan", choices=PLANS, default="oracle",
                        help="oracle: the oracle's points; described: picks and places at described centres")
    parser.add_argument("--describer", default="ground_truth",
                        help="the describer (a name, or a label with options: noisy:p_shape=0.2)")
    parser.add_argument("--bench", choices=list(BENCHES), default="kit", help="the episode source")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    bench = get_bench(args.bench)
    tasks = list(bench.task_ids()) if args.tasks == "all" else [bench.canonical(t) for t in args.tasks.split(",")]
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    rows = []
    for level in args.levels.split(","):
        for task in tasks:
            if level in bench.levels(task):
                rows.append(run_row(task, level, seeds, PlannerConfig(condition=args.condition), args.plan,
                                    args.describer, args.bench))
                print(f"{task} {level}: {rows[-1].successes}/{rows[-1].episodes}", file=sys.stderr, flush=True)
    if args.json:
        json.dump({"seeds": [seeds[0], seeds[-1]], "rows": [r.to_dict() for r in rows]}, sys.stdout, indent=2)
        return
    print("| task | level | perfect-text | oracle | main failure |\n| --- | --- | --- | --- | --- |")
    for r in rows:
        worst = r.reasons.most_common(1)[0][0] if r.reasons else ""
        print(f"| {r.task} | {r.level} | {r.successes}/{r.episodes} ({100 * r.rate:.0f} %) | "
              f"{r.oracle_successes}/{r.episodes} | {worst} |")


if __name__ == "__main__":
    main()
