"""The worker that runs inside the original VIMA-Bench's environment: JSON lines in on stdin, out on stdout.

It imports only the standard library, numpy, pybullet and vima_bench (run as a script by that environment's
Python, never imported by the kit), so the original's old dependencies never meet the kit's. Images travel as
base64 of their raw bytes with dtype and shape; segmentation keeps only the ids of objects (255 elsewhere).
"""

import base64
import hashlib
import json
import math
import os
import sys
import time
import traceback
from typing import Any

# Set by _load, once stdout is redirected: the original prints while it imports.
np: Any = None
p: Any = None
vima_bench: Any = None
PARTITION_TO_SPECS: Any = None
NOTHING = 255  # the segmentation value of no object (pybullet's -1 as uint8): the kit's NO_SEGMENT too
MOVED_MOST_MIN = 0.005  # a sweep meant the object it moved most, if it moved more than 5 mm

LEVEL_TO_PARTITION = {"L1": "placement_generalization", "L2": "combinatorial_generalization",
                      "L3": "novel_object_generalization", "L4": "novel_task_generalization"}


def _load():
    """Import the original (it prints while importing, so only after main's redirect) into this module."""
    global np, p, vima_bench, PARTITION_TO_SPECS
    import numpy
    import pybullet
    import vima_bench as original

    np, p, vima_bench, PARTITION_TO_SPECS = numpy, pybullet, original, original.PARTITION_TO_SPECS


def source_hash():
    """sha256 over the original's Python sources and partition files, in path order: which original this is."""
    root = os.path.dirname(vima_bench.__file__)
    digest = hashlib.sha256()
    for folder, dirs, files in sorted(os.walk(root)):
        dirs.sort()
        for name in sorted(files):
            if name.endswith((".py", ".json", ".yaml")):
                path = os.path.join(folder, name)
                digest.update(os.path.relpath(path, root).encode() + b"\0")
                with open(path, "rb") as handle:
                    digest.update(handle.read())
    return digest.hexdigest()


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
    _close_current()  # one environment per process (see CURRENT)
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


# The original calls pybullet without a client id in places (its end effectors, its prompt renders), so it only
# runs right as the first client of its process: a worker holds one episode at a time, as the original's own
# scripts do, and a sweep with several in flight runs several workers.
CURRENT: Any = None


class Episode:
    """One of the original's environments after reset: its objects, budget, last observation and steps."""

    def __init__(self, task, level, seed):
        self.task, self.level, self.seed = task, level, seed
        self.env = make(task, level, seed)
        # VIMA's evaluation allows the oracle's steps at construction (a reset may change them) and two bonus steps
        self.budget = int(self.env.task.oracle_max_steps) + 2
        self.obs = self.env.reset()
        self.objects = {int(k): v for k, v in self.env.meta_info["obj_id_to_info"].items()}
        self.actions = []  # what was stepped, to rebuild the episode after an oracle ran in this process
        self.pick: dict[str, bool] = {}
        primitive = self.env.task.primitive

        def watched(*args):  # the original keeps whether a pick held something to itself
            out = primitive(*args)
            self.pick["held"] = bool(out[1]) if isinstance(out, tuple) else True
            return out

        self.env.task.primitive = watched

    def step(self, action):
        self.pick.clear()
        self.actions.append(action)
        self.obs, _, done, info = self.env.step(action=action, skip_oracle=False)
        return done, info

    def close(self):
        self.env.close()


def _current():
    if CURRENT is None:
        raise RuntimeError("no episode is open in this worker")
    return CURRENT


def _close_current():
    global CURRENT
    if CURRENT is not None:
        CURRENT.close()
        CURRENT = None


def _image(array):
    array = np.ascontiguousarray(array)
    return {"dtype": str(array.dtype), "shape": list(array.shape), "data": base64.b64encode(array.tobytes()).decode()}


def _segm(segm, keep):
    """The segmentation with every id but the objects' (plane, table, robot) set to NOTHING."""
    segm = np.asarray(segm, dtype=np.uint8)
    return np.where(np.isin(segm, list(keep)), segm, NOTHING).astype(np.uint8)


def _views(obs, keep, views=None):
    return {view: {"rgb": _image(obs["rgb"][view]), "segm": _image(_segm(obs["segm"][view], keep))}
            for view in obs["rgb"] if views is None or view in views}


def _label(info):
    return {"shape": info["obj_name"], "texture": info["texture_name"]}


def _asset(name, asset):
    """One prompt picture: its kind, views and the objects it shows (id in its own render -> shape, texture)."""
    shown = asset["segm"]["obj_info"]
    shown = shown if isinstance(shown, list) else [shown]
    objects = [{"segm": int(o["obj_id"]), "shape": o["obj_name"], "texture": o["obj_color"]} for o in shown]
    keep = {o["segm"] for o in objects}
    views = {view: {"rgb": _image(rgb), "segm": _image(_segm(asset["segm"][view], keep))}
             for view, rgb in asset["rgb"].items()}
    return {"name": name, "kind": asset["placeholder_type"], "views": views, "objects": objects}


def _yaw(quaternion):
    x, y, z, w = quaternion
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _quaternion(yaw):
    return [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]


def _poses(env, objects):
    out = {}
    for body in objects:
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=env.client_id)
        out[str(body)] = [float(position[0]), float(position[1]), _yaw(orientation)]
    return out


def _probe(env, objects, x, y):
    """The object a ray straight down at (x, y) meets first (-1: none), as the suction would touch it."""
    hit = p.rayTest([x, y, 1.0], [x, y, -0.1], physicsClientId=env.client_id)[0]
    return int(hit[0]) if int(hit[0]) in objects else -1


def _clipped(env, action):
    return {k: np.clip(np.asarray(v, dtype=np.float32), env.action_space[k].low, env.action_space[k].high)
            for k, v in action.items()}


def open_episode(task, level, seed):
    """Make and reset one episode (closing any other); its prompt, pictures, first observation, objects and
    step budget."""
    global CURRENT
    _close_current()
    CURRENT = episode = Episode(task, level, seed)
    prompt, assets = episode.env.get_prompt_and_assets()
    return {"prompt": prompt, "assets": [_asset(n, a) for n, a in assets.items()],
            "views": _views(episode.obs, episode.objects), "budget": episode.budget,
            "end_effector": episode.env.meta_info["end_effector_type"],
            "objects": {str(k): _label(v) for k, v in episode.objects.items()},
            "poses": _poses(episode.env, episode.objects)}


def observe(views=None):
    """The last observation (the world does not change between steps)."""
    current = _current()
    return _views(current.obs, current.objects, views)


def step(start, end):
    """One primitive from start (x, y, yaw) to end (x, y, yaw), clipped to the action space; the verdict."""
    current = _current()
    action = _clipped(current.env, {"pose0_position": start[:2], "pose0_rotation": _quaternion(start[2]),
                                    "pose1_position": end[:2], "pose1_rotation": _quaternion(end[2])})
    done, info = current.step(action)
    return {"success": bool(info["success"]), "failure": bool(info["failure"]), "done": bool(done),
            "held": current.pick.get("held", True)}


def poses():
    current = _current()
    return _poses(current.env, current.objects)


def probe(x, y):
    current = _current()
    return _probe(current.env, current.objects, x, y)


def oracle_run():
    """The original's oracle on a fresh copy of the open episode: each action (start, end as x, y, yaw), the
    object it was meant for (what the suction touches first, or what a push moved most) and the outcome.
    The open episode is then rebuilt and its steps replayed, and must come back where it was."""
    global CURRENT
    live = _current()
    task, level, seed, taken, was = live.task, live.level, live.seed, list(live.actions), _poses(live.env, live.objects)
    _close_current()
    scratch = Episode(task, level, seed)
    try:
        out = _solve(scratch)
    finally:
        scratch.close()
    CURRENT = rebuilt = Episode(task, level, seed)
    for action in taken:
        rebuilt.step(action)
    now = _poses(rebuilt.env, rebuilt.objects)
    drift = max((math.dist(was[k][:2], now[k][:2]) for k in was), default=0.0)
    if set(now) != set(was) or drift > 1e-6:
        raise RuntimeError(f"the episode did not come back where it was after the oracle ran (moved {drift:.4f} m)")
    return out


def _solve(scratch):
    env, objects = scratch.env, scratch.objects
    act = env.task.oracle(env)
    actions, success, failure = [], False, False
    for _ in range(env.task.oracle_max_steps):
        action = act.act(scratch.obs)
        if action is None:
            break
        action = _clipped(env, action)
        start = [float(v) for v in action["pose0_position"][:2]] + [_yaw(action["pose0_rotation"])]
        end = [float(v) for v in action["pose1_position"][:2]] + [_yaw(action["pose1_rotation"])]
        before = _poses(env, objects)
        target = _probe(env, objects, start[0], start[1])
        done, info = scratch.step(action)
        if env.meta_info["end_effector_type"] == "spatula":
            after = _poses(env, objects)
            shift = {k: math.dist(before[k][:2], after[k][:2]) for k in before}
            moved = max(shift, key=lambda k: shift[k])
            target = int(moved) if shift[moved] > MOVED_MOST_MIN else -1
        actions.append({"start": start, "end": end, "target": target})
        success, failure = bool(info["success"]), bool(info["failure"])
        if done:
            break
    reason = "success" if success else "failure" if failure else "not done after the oracle's steps"
    return {"actions": actions, "success": success, "reason": reason}


def close():
    _close_current()
    return True


OPS: dict[str, Any] = {"partitions": partitions, "oracle": oracle, "open": open_episode, "observe": observe,
                       "step": step, "poses": poses, "probe": probe, "oracle_run": oracle_run, "close": close}


def main():
    # The original and PyBullet print to stdout (banners, "[INFO] 17 tasks loaded"): the protocol keeps a private
    # copy of stdout, and everything else printed, by Python or by C, goes to stderr.
    protocol = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    _load()
    protocol.write(json.dumps({"ready": True, "numpy": np.__version__, "source": source_hash()}) + "\n")
    for line in sys.stdin:
        request = json.loads(line)
        try:
            reply = {"ok": OPS[request["op"]](**request.get("args", {}))}
        except Exception as exc:  # a failed request is an answer; the worker goes on serving
            reply = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}
        protocol.write(json.dumps(reply) + "\n")


if __name__ == "__main__":
    main()
