"""How often a suction probe at a free object's described centre, mapped through a plane, lands on it."""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

HEIGHTS = ("0", "0.01", "centroid")  # plane heights in metres; "centroid": each object's centroid_height


@dataclass
class ProbeTally:
    """Free objects probed (and their shapes), hits per mapping height, and the shapes of the misses."""

    objects: int = 0
    shapes: Counter[str] = field(default_factory=Counter)
    hits: Counter[str] = field(default_factory=Counter)
    misses: dict[str, Counter[str]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"objects": self.objects, "shapes": dict(self.shapes.most_common()), "hits": dict(self.hits),
                "misses": {h: dict(c.most_common()) for h, c in self.misses.items()}}


def probe_episode(task_id: str, level: str, seed: int, heights: Sequence[str], tally: ProbeTally) -> None:
    """Probe every free scene object of one episode at its described centre, once per mapping height."""
    from nlap_local.perception import describe
    from nlap_local.perception.space import centroid_height, space_to_table
    from nlap_local.sim.effectors import probe
    from nlap_local.tasks import get_task
    from nlap_local.tasks.views import open_episode

    task = get_task(task_id)
    with task.build(task.sample(seed, level)) as episode:
        opened = open_episode(task, episode)
        description = describe(opened.view, privileged=opened.privileged)
        for obj in description.environment.objects:
            body = description.id_to_segm.get(obj.id)
            if body is None or obj.position is None or episode.world.object(body).fixed:
                continue
            sim_obj = episode.world.object(body)
            tally.objects += 1
            tally.shapes[sim_obj.shape] += 1
            for h in heights:
                z = centroid_height(sim_obj.shape, sim_obj.scale[2]) if h == "centroid" else float(h)
                if probe(episode.world, space_to_table(obj.position.x, obj.position.y, z))[0] == body:
                    tally.hits[h] += 1
                else:
                    tally.misses.setdefault(h, Counter())[sim_obj.shape] += 1


def main(argv: Sequence[str] | None = None) -> None:
    """Print, per mapping height, how many free objects a probe at the described centre picks."""
    from nlap_local.tasks import TASK_IDS, get_task

    parser = argparse.ArgumentParser(prog="python -m nlap_local.benchmarks.pick_probe", description=(
        "Probe every free object of every task's episodes at its described centre, mapped onto planes "
        "of several heights, and count how often the suction probe lands on that object."))
    parser.add_argument("--seeds", type=int, default=6, help="episodes per task (seeds FIRST .. FIRST+N-1)")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--heights", default=",".join(HEIGHTS), help="plane heights in metres, or 'centroid'")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    heights = [h.strip() for h in args.heights.split(",") if h.strip()]
    for h in heights:
        if h == "centroid":
            continue
        try:
            float(h)
        except ValueError:
            parser.error(f"--heights: {h!r} is neither a height in metres nor 'centroid'")
    tally = ProbeTally()
    for task_id in TASK_IDS:
        level = get_task(task_id).levels[0]
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            probe_episode(task_id, level, seed, heights, tally)
        print(f"{task_id}: {tally.objects} free objects so far", file=sys.stderr, flush=True)
    if args.json:
        json.dump(tally.to_dict(), sys.stdout, indent=2)
        return
    print(f"free objects: {tally.objects} ({args.seeds} seeds of every task, first level)\n")
    print("| plane height | picked | misses by shape |\n| --- | --- | --- |")
    for h in heights:
        misses = ", ".join(f"{s} {n}" for s, n in tally.misses.get(h, Counter()).most_common())
        print(f"| {h} | {tally.hits[h]}/{tally.objects} | {misses or '-'} |")


if __name__ == "__main__":
    main()
