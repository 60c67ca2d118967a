"""The same 16-episode slice through the local executor and a local Ray cluster: wall times, Ray's overhead per
episode, and whether the records agree but for timings and provenance.

    .venv/bin/python scripts/bench_ray.py [--model ID] [--max-tokens N] [--out DIR]

The cluster is one Ray node on 127.0.0.1 with as many CPUs as actors (default 1), so both executors decode
with the same threads: what differs is Ray's own cost (starting the cluster and the actor, loading the model
in it, shipping records and transcripts back).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

VARYING = {"seconds", "finished_at", "ray_node"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="smollm2-135m-instruct-q4_1")
    parser.add_argument("--max-tokens", type=int, default=256)
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="keep the two run folders here")
    args = parser.parse_args()

    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # every Ray address on 127.0.0.1
    import ray
    from ray._private import ray_constants

    from nlap_local.eval.run import run_sweep, store_for
    from nlap_local.eval.store import cell_key
    from nlap_local.eval.sweep import SweepConfig, validate

    ray_constants.ENABLE_RAY_CLUSTER = False
    out = args.out or Path(tempfile.mkdtemp(prefix="nlap-bench-ray-"))
    config = validate(SweepConfig(tasks=("visual_manipulation", "rotate"), levels=("L1",), episodes=4,
                                  models=(args.model,), conditions=("cot", "no_cot"), parallel=args.parallel,
                                  max_tokens=args.max_tokens, transcripts=True))
    clock = time.perf_counter()
    run_sweep(config, out / "local", progress=False)
    local_s = time.perf_counter() - clock

    clock = time.perf_counter()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, object_store_memory=100 * 1024 * 1024)
    started_s = time.perf_counter() - clock
    run_sweep(replace(config, executor="ray"), out / "ray", progress=False)
    ray.shutdown()
    ray_s = time.perf_counter() - clock

    def records(folder: Path) -> dict[tuple[str, ...], dict[str, object]]:
        rows = store_for(folder).load(repair=False).records
        return {cell_key(r): {k: v for k, v in r.items() if k not in VARYING} for r in rows}

    same = records(out / "local") == records(out / "ray")
    n = len(records(out / "local"))
    print(f"model {args.model}, {n} episodes, parallel {args.parallel}, max_tokens {args.max_tokens}")
    print(f"local executor: {local_s:.1f} s ({local_s / n:.2f} s/episode)")
    print(f"ray executor:   {ray_s:.1f} s ({ray_s / n:.2f} s/episode), of which starting Ray {started_s:.1f} s")
    print(f"ray overhead:   {(ray_s - local_s) / n:+.2f} s/episode ({ray_s / local_s:.2f}x)")
    print(f"records identical but for timings and provenance: {same}")
    print(f"run folders: {out}")


if __name__ == "__main__":
    main()
