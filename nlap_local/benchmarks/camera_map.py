"""How far the kit's front-view-to-table mapping puts each object from where a bench says it is (kit, original)."""

# The kit describes an object at its front-view mask centroid and maps that through its model of VIMA-Bench's
# front camera onto the plane at the object's centroid height (perception.space.object_to_table). If the
# original's camera differed from the kit's model, every coordinate a model reads on the original would be off:
# this measures the error on both benches, per object, against the bench's own pose of the object.

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass
class MappingErrors:
    """Per bench: the distance (m) between each visible object's mapped centroid and its pose, and by shape."""

    bench: str
    errors: list[float] = field(default_factory=list)
    by_shape: dict[str, list[float]] = field(default_factory=dict)
    episodes: int = 0

    def summary(self) -> dict[str, Any]:
        ordered = sorted(self.errors)
        worst = max(self.by_shape, key=lambda s: statistics.median(self.by_shape[s])) if self.by_shape else None
        return {"bench": self.bench, "episodes": self.episodes, "objects": len(ordered),
                "median_cm": round(100 * statistics.median(ordered), 2) if ordered else None,
                "p95_cm": round(100 * ordered[int(0.95 * (len(ordered) - 1))], 2) if ordered else None,
                "max_cm": round(100 * ordered[-1], 2) if ordered else None,
                "worst_shape": worst,
                "worst_shape_median_cm": round(100 * statistics.median(self.by_shape[worst]), 2) if worst else None}


def measure_episode(bench_name: str, task: str, level: str, seed: int, into: MappingErrors) -> None:
    """Map every visible workspace object's front mask centroid to the table and compare with its pose."""
    from nlap_local.env.view import FRONT_VIEW
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception.segments import mask_of
    from nlap_local.perception.space import in_space, object_to_table, pixel_to_space

    with get_bench(bench_name).open(task, level, seed) as opened:
        privileged = opened.privileged
        assert privileged is not None, f"the {bench_name} bench has no poses to compare with"
        segm = opened.view.observe((FRONT_VIEW,))[FRONT_VIEW].segm
        poses = privileged.poses()
        for body, label in privileged.scene_labels().items():
            mask = mask_of(segm, body)
            if mask is None:
                continue
            x, y = object_to_table(*in_space(*pixel_to_space(mask.row, mask.col)), label.shape)
            pose = poses[label.key]
            error = math.dist((x, y), (pose.x, pose.y))
            into.errors.append(error)
            into.by_shape.setdefault(label.shape, []).append(error)
    into.episodes += 1


def measure(benches: Sequence[str], tasks: Sequence[str] | None, levels: Sequence[str],
            seeds: Sequence[int]) -> list[MappingErrors]:
    from nlap_local.eval.benches import get_bench

    out = []
    for name in benches:
        bench = get_bench(name)
        errors = MappingErrors(name)
        for task in tasks or bench.task_ids():
            for level in levels:
                if level not in bench.levels(task):
                    continue
                for seed in seeds:
                    measure_episode(name, task, level, seed, errors)
                    print(f"{name} {task} {level} seed {seed}: {len(errors.errors)} objects", file=sys.stderr)
        out.append(errors)
    return out


def table(results: Sequence[MappingErrors]) -> str:
    lines = ["| bench | episodes | objects | median (cm) | 95th pct (cm) | max (cm) | worst shape (median cm) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        s = r.summary()
        lines.append(f"| {s['bench']} | {s['episodes']} | {s['objects']} | {s['median_cm']} | {s['p95_cm']} | "
                     f"{s['max_cm']} | {s['worst_shape']} ({s['worst_shape_median_cm']}) |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--bench", action="append", help="kit, vimabench (repeatable; default both)")
    parser.add_argument("--tasks", default="all", help="comma-separated task ids, or all")
    parser.add_argument("--levels", default="L1,L4")
    parser.add_argument("--seeds", type=int, default=3, help="seeds FIRST .. FIRST + N - 1 of every task")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    tasks = None if args.tasks == "all" else [t.strip() for t in args.tasks.split(",")]
    results = measure(args.bench or ["kit", "vimabench"], tasks, [lv.strip() for lv in args.levels.split(",")],
                      range(args.first_seed, args.first_seed + args.seeds))
    print(json.dumps([r.summary() for r in results], indent=1) if args.json else table(results))


if __name__ == "__main__":
    main()
