"""The worker that runs inside the original VIMA-Bench's environment: JSON lines in on stdin, out on stdout.

It imports only the standard library, numpy and vima_bench (run as a script by that environment's Python, never
imported by the kit), so the original's old dependencies never meet the kit's.
"""

import json
import os
import sys
import time
import traceback
from typing import Any

# Set by _load, once stdout is redirected: the original prints while it imports.
np: Any = None
vima_bench: Any = None
PARTITION_TO_SPECS: Any = None

LEVEL_TO_PARTITION = {"L1": "placement_generalization", "L2": "combinatorial_generalization",
                      "L3": "novel_object_generalization", "L4": "novel_task_generalization"}


def _load():
    """Import the original (it prints while importing, so only after main's redirect) into this module."""
    global np, vima_bench, PARTITION_TO_SPECS
    import numpy
    import vima_bench as original

    np, vima_bench, PARTITION_TO_SPECS = numpy, original, original.PARTITION_TO_SPECS


def partitions():
    """Level -> the tasks the original evaluates at it (its test partition files)."""
    return {level: sorted(PARTITION_TO_SPECS["test"][name]) for level, name in LEVEL_TO_PARTITION.items()}


def make(task, level, seed):
    specs = PARTITION_TO_SPECS["test"][LEVEL_TO_PARTITION[level]]
    if task not in specs:
        raise KeyError(f"the original does not evaluate {task} at {level}")
    return vima_bench.make(task, modalities=["rgb", "segm"], task_kwargs=specs[task] or {}, seed=seed)


def oracle(task, level, seed):
    """The original's own oracle on one episode, as its scripts/oracle/run.py drives it (actions clipped to the
    action space, oracle-only goals updated), judged by the original's info["success"]."""
    started = time.perf_counter()
    env = make(task, level, seed)
    try:
        obs = env.reset()
        act = env.task.oracle(env)
        success, failure, steps = False, False, 0
        for _ in range(env.task.oracle_max_steps):
            action = act.act(obs)
            if action is None:
                break
            action = {k: np.clip(v, env.action_space[k].low, env.action_space[k].high) for k, v in action.items()}
            obs, _, done, info = env.step(action=action, skip_oracle=False)
            steps += 1
            success, failure = bool(info["success"]), bool(info["failure"])
            if done:
                break
        reason = "success" if success else "failure" if failure else "not done after the oracle's steps"
        return {"task": task, "level": level, "seed": seed, "success": success, "steps": steps, "reason": reason,
                "seconds": time.perf_counter() - started}
    finally:
        env.close()


OPS: dict[str, Any] = {"partitions": partitions, "oracle": oracle}


def main():
    # The original and PyBullet print to stdout (banners, "[INFO] 17 tasks loaded"): the protocol keeps a private
    # copy of stdout, and everything else printed, by Python or by C, goes to stderr.
    protocol = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    _load()
    protocol.write(json.dumps({"ready": True, "numpy": np.__version__}) + "\n")
    for line in sys.stdin:
        request = json.loads(line)
        try:
            reply = {"ok": OPS[request["op"]](**request.get("args", {}))}
        except Exception as exc:  # a failed request is an answer; the worker goes on serving
            reply = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}
        protocol.write(json.dumps(reply) + "\n")


if __name__ == "__main__":
    main()
