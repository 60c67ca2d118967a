"""How well a describer that reads pixels names what ground truth names, on held-out seeds of all 17 tasks."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from nlap_local.perception.description import ImageDescription

ROTATION_TOLERANCE = 15  # degrees, the target


@dataclass
class Tally:
    """Objects compared with ground truth for one group (prompt pictures, or the workspace)."""

    objects: int = 0
    shape: int = 0
    texture: int = 0
    rotated: int = 0
    rotation: int = 0
    shape_confusions: Counter[tuple[str, str]] = field(default_factory=Counter)
    texture_confusions: Counter[tuple[str, str]] = field(default_factory=Counter)
    rotation_misses: Counter[str] = field(default_factory=Counter)

    def to_dict(self, top: int = 8) -> dict[str, Any]:
        def share(k: int, n: int) -> float | None:
            return round(k / n, 4) if n else None

        return {"objects": self.objects, "shape": share(self.shape, self.objects),
                "texture": share(self.texture, self.objects), "rotated": self.rotated,
                f"rotation_within_{ROTATION_TOLERANCE}": share(self.rotation, self.rotated),
                "shape_confusions": [f"{a} -> {b}: {n}" for (a, b), n in self.shape_confusions.most_common(top)],
                "texture_confusions": [f"{a} -> {b}: {n}" for (a, b), n in self.texture_confusions.most_common(top)],
                "rotation_misses_by_shape": dict(self.rotation_misses.most_common(top))}


@dataclass
class Measurement:
    """Per group tallies, images whose objects line up with ground truth's, and the describer's time."""

    groups: dict[str, Tally] = field(default_factory=lambda: {"prompt": Tally(), "scene": Tally()})
    images: int = 0
    aligned: int = 0  # same objects, same centres and sizes, same listing order as ground truth
    episodes: int = 0
    seconds: float = 0.0  # describing, less rendering the current views (the bench's cost, not the describer's)
    render_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        objects = sum(t.objects for t in self.groups.values())
        return {"episodes": self.episodes, "images": self.images, "images_aligned_with_ground_truth": self.aligned,
                "ms_per_object": round(1000 * self.seconds / max(objects, 1), 2),
                "render_ms_per_episode": round(1000 * self.render_seconds / max(self.episodes, 1), 1),
                **{name: tally.to_dict() for name, tally in self.groups.items()}}


def compare_image(truth: ImageDescription, read: ImageDescription, tally: Tally) -> bool:
    """Tally one image's objects (in listing order) if they line up with ground truth's; False if they do not."""
    from nlap_local.perception.segments import period_of

    if [(o.position, o.size) for o in truth.objects] != [(o.position, o.size) for o in read.objects]:
        return False
    for t, r in zip(truth.objects, read.objects, strict=True):
        tally.objects += 1
        tally.shape += t.shape == r.shape
        tally.texture += t.texture == r.texture
        if t.shape != r.shape:
            tally.shape_confusions[(t.shape, r.shape)] += 1
        if t.texture != r.texture:
            tally.texture_confusions[(t.texture, r.texture)] += 1
        if t.rotation is not None and period_of(t.shape):
            period = period_of(t.shape)
            gap = abs((r.rotation or 0) - t.rotation) % period
            tally.rotated += 1
            if min(gap, period - gap) <= ROTATION_TOLERANCE:
                tally.rotation += 1
            else:
                tally.rotation_misses[t.shape] += 1
    return True


def measure(describer: str, seeds: Sequence[int], tasks: Sequence[str] | None = None,
            progress: bool = False, bench_name: str = "kit") -> Measurement:
    """Describe every level of every task of a bench for `seeds` with ground truth and with `describer`, and
    compare (on the original VIMA-Bench: its own renders, which no learned describer was trained on)."""
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception import describe

    bench = get_bench(bench_name)
    out = Measurement()
    for task in tasks or bench.task_ids():
        for level in bench.levels(task):
            for seed in seeds:
                with bench.open(task, level, seed) as opened:
                    truth = describe(opened.view, privileged=opened.privileged)
                    describe(opened.view, describer)  # warm: loading the weights is not per object
                    started = time.perf_counter()
                    opened.view.observe()
                    rendered = time.perf_counter()
                    read = describe(opened.view, describer)
                    done = time.perf_counter()
                    out.render_seconds += rendered - started
                    out.seconds += max(0.0, (done - rendered) - (rendered - started))
                pairs = [*zip(truth.prompt_images, read.prompt_images, strict=True),
                         (truth.environment, read.environment)]
                for k, (t, r) in enumerate(pairs):
                    out.images += 1
                    out.aligned += compare_image(t, r, out.groups["scene" if k == len(pairs) - 1 else "prompt"])
                out.episodes += 1
        if progress:
            print(f"{task}: {out.episodes} episodes so far", file=sys.stderr, flush=True)
    return out


def main(argv: Sequence[str] | None = None) -> None:
    from nlap_local.eval.describer_training import HELDOUT_SEEDS

    parser = argparse.ArgumentParser(prog="python -m nlap_local.benchmarks.describers", description=(
        "Shape, texture and rotation accuracy of a describer against ground truth, for prompt pictures and the "
        "workspace apart, on the learned describer's held-out seeds of every task at every level."))
    parser.add_argument("--describer", default="learned")
    parser.add_argument("--seeds", type=int, default=len(HELDOUT_SEEDS), help="held-out seeds per task and level")
    parser.add_argument("--tasks", default="all", help="comma-separated task ids, or 'all'")
    parser.add_argument("--bench", default="kit", help="kit, or vimabench: the original (make vimabench)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    seeds = range(HELDOUT_SEEDS.start, HELDOUT_SEEDS.start + args.seeds)
    tasks = None if args.tasks == "all" else [t.strip() for t in args.tasks.split(",")]
    result = measure(args.describer, seeds, tasks, progress=True, bench_name=args.bench).to_dict()
    result = {"describer": args.describer, "bench": args.bench, "seeds": [seeds.start, seeds.stop - 1], **result}
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        return
    print(f"{args.describer} on {args.bench}, seeds {seeds.start}-{seeds.stop - 1} of every task and level: "
          f"{result['episodes']} "
          f"episodes, {result['images_aligned_with_ground_truth']}/{result['images']} images aligned with ground "
          f"truth, {result['ms_per_object']} ms per object (besides rendering the current views: "
          f"{result['render_ms_per_episode']} ms per episode)\n")
    print("| objects | n | shape | texture | rotation within 15 (n) |\n| --- | --- | --- | --- | --- |")
    for name in ("prompt", "scene"):
        g = result[name]
        rotation = "-" if g["rotated"] == 0 else f"{g['rotation_within_15']:.1%} ({g['rotated']})"
        print(f"| {name} | {g['objects']} | {g['shape']:.1%} | {g['texture']:.1%} | {rotation} |")
    for name in ("prompt", "scene"):
        g = result[name]
        print(f"\n{name}: shape confusions {g['shape_confusions'] or '-'}\n{name}: texture confusions "
              f"{g['texture_confusions'] or '-'}\n{name}: rotation misses {g['rotation_misses_by_shape'] or '-'}")


if __name__ == "__main__":
    main()
