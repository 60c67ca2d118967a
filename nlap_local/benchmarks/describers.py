"""How well a describer that reads pixels names and finds what ground truth lists, on held-out seeds of all 17 tasks."""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from nlap_local.perception.description import ImageDescription, ObjectDescription

ROTATION_TOLERANCE = 15  # degrees, the target
MATCH_RADIUS = 48.0  # LLM units (6 front-view pixels): a read centre farther from every true one is a false detection
GROUPS = ("prompt", "scene")  # prompt pictures (objects, scenes, frames), and the workspace


@dataclass
class Tally:
    """Objects compared with ground truth for one group; names are scored on the objects matched to a true one."""

    truth: int = 0  # objects ground truth lists
    read: int = 0  # objects the describer lists
    matched: int = 0
    shape: int = 0
    texture: int = 0
    rotated: int = 0  # matched objects whose rotation ground truth reports and whose shape has a period
    rotation: int = 0  # of those, within ROTATION_TOLERANCE degrees and of the right shape
    positioned: int = 0  # matched objects with a centre (scene pictures)
    centre_error: float = 0.0  # summed distance of read from true centres, LLM units
    shapes: Counter[tuple[str, str]] = field(default_factory=Counter)  # (true, read) of every matched object
    textures: Counter[tuple[str, str]] = field(default_factory=Counter)
    rotation_errors: list[tuple[str, int, int]] = field(default_factory=list)  # (true shape, period, signed error)

    def to_dict(self, top: int = 8) -> dict[str, Any]:
        def share(k: int | float, n: int) -> float | None:
            return round(k / n, 4) if n else None

        wrong_shapes = Counter({pair: n for pair, n in self.shapes.items() if pair[0] != pair[1]})
        wrong_textures = Counter({pair: n for pair, n in self.textures.items() if pair[0] != pair[1]})
        misses = Counter(shape for shape, period, error in self.rotation_errors if abs(error) > ROTATION_TOLERANCE)
        return {"objects": self.matched, "shape": share(self.shape, self.matched),
                "texture": share(self.texture, self.matched), "rotated": self.rotated,
                f"rotation_within_{ROTATION_TOLERANCE}": share(self.rotation, self.rotated),
                "truth_objects": self.truth, "read_objects": self.read,
                "precision": share(self.matched, self.read), "recall": share(self.matched, self.truth),
                "centre_error": share(self.centre_error, self.positioned),
                "shape_confusions": [f"{a} -> {b}: {n}" for (a, b), n in wrong_shapes.most_common(top)],
                "texture_confusions": [f"{a} -> {b}: {n}" for (a, b), n in wrong_textures.most_common(top)],
                "rotation_misses_by_shape": dict(misses.most_common(top)),
                "shape_pairs": sorted([a, b, n] for (a, b), n in self.shapes.items()),
                "texture_pairs": sorted([a, b, n] for (a, b), n in self.textures.items()),
                "rotation_errors": sorted([s, p, e] for s, p, e in self.rotation_errors)}


@dataclass
class Measurement:
    """Per group tallies, images whose objects line up with ground truth's exactly, and the describer's cost."""

    groups: dict[str, Tally] = field(default_factory=lambda: {name: Tally() for name in GROUPS})
    images: int = 0
    aligned: int = 0  # same objects, same centres and sizes, same listing order as ground truth
    episodes: int = 0
    seconds: float = 0.0  # describing, less rendering the current views (the bench's cost, not the describer's)
    render_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        objects = sum(t.read for t in self.groups.values())
        return {"episodes": self.episodes, "images": self.images, "images_aligned_with_ground_truth": self.aligned,
                "ms_per_object": round(1000 * self.seconds / max(objects, 1), 2),
                "ms_per_image": round(1000 * self.seconds / max(self.images, 1), 2),
                "render_ms_per_episode": round(1000 * self.render_seconds / max(self.episodes, 1), 1),
                "peak_rss_mb": round(peak_rss_mb(), 1),
                **{name: tally.to_dict() for name, tally in self.groups.items()}}


def peak_rss_mb() -> float:
    """This process's peak resident set (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def match(truth: Sequence[ObjectDescription], read: Sequence[ObjectDescription]) -> list[tuple[int, int]]:
    """(true index, read index) pairs: nearest centres first within MATCH_RADIUS; in order where there are none
    (single-object pictures list no centre)."""
    if not all(o.position is not None for o in (*truth, *read)):
        return [(i, i) for i in range(min(len(truth), len(read)))]
    candidates = sorted((distance(t, r), i, j) for i, t in enumerate(truth) for j, r in enumerate(read)
                        if distance(t, r) <= MATCH_RADIUS)
    used_true: set[int] = set()
    used_read: set[int] = set()
    pairs = []
    for _, i, j in candidates:
        if i not in used_true and j not in used_read:
            pairs.append((i, j))
            used_true.add(i)
            used_read.add(j)
    return sorted(pairs)


def distance(a: ObjectDescription, b: ObjectDescription) -> float:
    assert a.position is not None and b.position is not None
    return math.hypot(a.position.x - b.position.x, a.position.y - b.position.y)


def signed_gap(read: int, true: int, period: int) -> int:
    """read - true folded into [-period / 2, period / 2)."""
    return (read - true + period // 2) % period - period // 2


def compare_image(truth: ImageDescription, read: ImageDescription, tally: Tally) -> bool:
    """Tally one image's objects; True if they line up with ground truth's exactly (same centres, sizes, order)."""
    from nlap_local.perception.segments import period_of

    tally.truth += len(truth.objects)
    tally.read += len(read.objects)
    for i, j in match(truth.objects, read.objects):
        t, r = truth.objects[i], read.objects[j]
        tally.matched += 1
        tally.shape += t.shape == r.shape
        tally.texture += t.texture == r.texture
        tally.shapes[(t.shape, r.shape)] += 1
        tally.textures[(t.texture, r.texture)] += 1
        if t.position is not None and r.position is not None:
            tally.positioned += 1
            tally.centre_error += distance(t, r)
        if t.rotation is not None and (period := period_of(t.shape)):
            error = signed_gap(r.rotation or 0, t.rotation, period)
            tally.rotated += 1
            tally.rotation += abs(error) <= ROTATION_TOLERANCE and t.shape == r.shape
            tally.rotation_errors.append((t.shape, period, error))
    return [(o.position, o.size) for o in truth.objects] == [(o.position, o.size) for o in read.objects]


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
                    if not out.episodes:  # the first description loads the weights: not a per-object cost
                        describe(opened.view, describer, privileged=opened.privileged)
                    started = time.perf_counter()
                    opened.view.observe()
                    rendered = time.perf_counter()
                    read = describe(opened.view, describer, privileged=opened.privileged)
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
            print(f"{describer}: {task}: {out.episodes} episodes so far", file=sys.stderr, flush=True)
    return out


def main(argv: Sequence[str] | None = None) -> None:
    from nlap_local.eval.describer_training import HELDOUT_SEEDS

    parser = argparse.ArgumentParser(prog="python -m nlap_local.benchmarks.describers", description=(
        "Shape, texture and rotation accuracy, detection precision and recall and centre error of a describer "
        "against ground truth, for prompt pictures and the workspace apart, on the learned describer's held-out "
        "seeds of every task at every level. `nlap bench describers` runs it once per describer."))
    parser.add_argument("--describer", default="learned")
    parser.add_argument("--seeds", type=int, default=len(HELDOUT_SEEDS), help="held-out seeds per task and level")
    parser.add_argument("--first-seed", type=int, default=HELDOUT_SEEDS.start)
    parser.add_argument("--tasks", default="all", help="comma-separated task ids, or 'all'")
    parser.add_argument("--bench", default="kit", help="kit, or vimabench: the original (make vimabench)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    tasks = None if args.tasks == "all" else [t.strip() for t in args.tasks.split(",")]
    result = measure(args.describer, seeds, tasks, progress=True, bench_name=args.bench).to_dict()
    result = {"describer": args.describer, "bench": args.bench, "seeds": [seeds.start, seeds.stop - 1], **result}
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        return
    print(summary(result))


def summary(result: dict[str, Any]) -> str:
    """The measurement as markdown: one header line, a table per group, the dominant confusions."""
    lines = [f"{result['describer']} on {result['bench']}, seeds {result['seeds'][0]}-{result['seeds'][1]} of every "
             f"task and level: {result['episodes']} episodes, {result['images_aligned_with_ground_truth']}/"
             f"{result['images']} images aligned with ground truth, {result['ms_per_image']} ms per image "
             f"({result['ms_per_object']} per object; rendering the current views besides: "
             f"{result['render_ms_per_episode']} ms per episode), peak RSS {result['peak_rss_mb']} MB", "",
             "| objects | n | shape | texture | rotation within 15 (n) | precision | recall | centre error |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name in GROUPS:
        g = result[name]
        rotation = "-" if not g["rotated"] else f"{g['rotation_within_15']:.1%} ({g['rotated']})"
        centre = "-" if g["centre_error"] is None else f"{g['centre_error']:.1f}"
        lines.append(f"| {name} | {g['objects']} | {_pct(g['shape'])} | {_pct(g['texture'])} | {rotation} | "
                     f"{_pct(g['precision'])} | {_pct(g['recall'])} | {centre} |")
    for name in GROUPS:
        g = result[name]
        lines += ["", f"{name}: shape confusions {', '.join(g['shape_confusions']) or '-'}",
                  f"{name}: texture confusions {', '.join(g['texture_confusions']) or '-'}",
                  f"{name}: rotation misses {g['rotation_misses_by_shape'] or '-'}"]
    return "\n".join(lines)


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.1%}"


if __name__ == "__main__":
    main()
