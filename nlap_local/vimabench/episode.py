"""An episode of the original VIMA-Bench split along the agent/benchmark line: the agent's view, the privileged side."""

# The worker hands over everything at once (pictures, labels, poses); this module keeps them apart: the view
# holds pictures and the verdict only, and the labels, poses, probe and oracle sit behind Privileged.

from __future__ import annotations

import base64
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from nlap_local.env.actions import PICK_AND_PLACE, SWEEP, Action, PlanarPose, StepResult
from nlap_local.env.privileged import ObjectLabel, OracleAction, OracleRun
from nlap_local.env.view import VIEWS, CameraImage, PromptPicture, PromptView, TaskFacts, vima_role
from nlap_local.vimabench.client import VimaBenchError, Worker

VIMABENCH = "vimabench"  # the bench name of the original's episodes
PRIMITIVE_OF = {"suction": PICK_AND_PLACE, "spatula": SWEEP}  # the original's end effector -> the kit's primitive
PROMPT_KEY = "prompt_"  # the key of a prompt object no workspace object looks like (the kit's convention)


def array(encoded: Mapping[str, Any]) -> np.ndarray:
    """An image the worker sent (base64 raw bytes, dtype, shape)."""
    data = np.frombuffer(base64.b64decode(encoded["data"]), dtype=np.dtype(encoded["dtype"]))
    return data.reshape(encoded["shape"])


def camera_images(views: Mapping[str, Any]) -> dict[str, CameraImage]:
    """The worker's views (RGB channel-first, as VIMA-Bench observes) as the kit's CameraImages (HWC)."""
    return {view: CameraImage(view, np.ascontiguousarray(array(image["rgb"]).transpose(1, 2, 0)), array(image["segm"]))
            for view, image in views.items()}


def reading_order(text: str, names: Sequence[str]) -> list[str]:
    """Picture names in the order their `{name}` tokens appear in the prompt."""
    return sorted(names, key=lambda name: text.find("{" + name + "}"))


class VimaView:
    """An episode of the original as an agent sees it (env.view.EpisodeView): its pictures and its verdict."""

    bench = VIMABENCH

    def __init__(self, worker: Worker, task: str, level: str, seed: int, facts: TaskFacts,
                 opened: Mapping[str, Any]) -> None:
        self.task, self.level, self.seed = task, level, seed
        self.facts = replace(facts, primitive=PRIMITIVE_OF[opened["end_effector"]], step_budget=opened["budget"])
        self.__worker = worker
        text: str = opened["prompt"]
        assets = {a["name"]: a for a in opened["assets"]}
        pictures = tuple(PromptPicture(name, assets[name]["kind"], vima_role(name, assets[name]["kind"]),
                                       camera_images(assets[name]["views"]))
                         for name in reading_order(text, list(assets)))
        self.__prompt = PromptView(text, pictures)
        self.__observed = camera_images(opened["views"])
        self.__steps = 0
        self.__result = StepResult(False, False, "not done", 0)

    @property
    def prompt(self) -> PromptView:
        return self.__prompt

    @property
    def result(self) -> StepResult:
        return self.__result

    @property
    def steps_taken(self) -> int:
        return self.__steps

    @property
    def steps_left(self) -> int:
        return max(0, self.facts.step_budget - self.__steps)

    def observe(self, views: Sequence[str] = VIEWS) -> dict[str, CameraImage]:
        return {view: self.__observed[view] for view in views}

    def step(self, action: Action) -> StepResult:
        """One primitive on the original (clipped to its action space there); its `info` is the verdict."""
        if self.__result.done:
            return self.__result
        start, end = action.start, action.end
        out = self.__worker.call("step", start=[start.x, start.y, start.yaw], end=[end.x, end.y, end.yaw])
        self.__steps += 1
        self.__observed = camera_images(self.__worker.call("observe"))
        executed = bool(out["held"])
        success, failure = bool(out["success"]), bool(out["failure"])
        if success:
            reason = "the original's success check is met"
        elif failure:
            reason = "the original's check failed the episode"
        elif out["done"]:
            failure, reason = True, "the robot's motion timed out"
        elif self.__steps >= self.facts.step_budget:
            failure, reason = True, f"step budget of {self.facts.step_budget} used up"
        else:
            reason = "not done"
        if not executed:
            reason = f"{reason} (the suction held nothing)"
        self.__result = StepResult(success, failure, reason, self.__steps, executed)
        return self.__result


class VimaPrivileged:
    """What only the original knows about one of its episodes (env.privileged.Privileged): its object metadata
    and segmentation ids, poses, a ray probe and its own oracle."""

    def __init__(self, worker: Worker, opened: Mapping[str, Any]) -> None:
        self.__worker = worker
        labels = {int(segm): (o["shape"], o["texture"]) for segm, o in opened["objects"].items()}
        self.__keys = workspace_keys(labels)
        self.__looks = labels
        self.__pictures = {a["name"]: picture_keys([(o["segm"], o["shape"], o["texture"]) for o in a["objects"]],
                                                   labels, self.__keys)
                           for a in opened["assets"]}

    def picture_labels(self, name: str) -> dict[int, ObjectLabel]:
        """The original keeps no poses of its prompt renders' objects: their yaw reads 0."""
        return dict(self.__pictures[name])

    def scene_labels(self) -> dict[int, ObjectLabel]:
        now = self.__now()
        return {segm: ObjectLabel(self.__keys[segm], *self.__looks[segm], now[segm].yaw) for segm in self.__keys}

    def poses(self) -> dict[str, PlanarPose]:
        return {self.__keys[segm]: pose for segm, pose in self.__now().items()}

    def probe(self, x: float, y: float) -> int:
        return int(self.__worker.call("probe", x=x, y=y))

    def key_of(self, segm: int) -> str | None:
        return self.__keys.get(segm)

    def oracle_run(self) -> OracleRun:
        """The original's oracle on a fresh copy of the episode (the worker rebuilds this one after it)."""
        run = self.__worker.call("oracle_run")
        actions = tuple(OracleAction(Action(PlanarPose(*a["start"]), PlanarPose(*a["end"])), int(a["target"]))
                        for a in run["actions"])
        return OracleRun(actions, bool(run["success"]), run["reason"])

    def __now(self) -> dict[int, PlanarPose]:
        return {int(segm): PlanarPose(*pose) for segm, pose in self.__worker.call("poses").items()}


def workspace_keys(labels: Mapping[int, tuple[str, str]]) -> dict[int, str]:
    """A readable unique key per workspace object: "shape texture", numbered where several look alike."""
    looks = Counter(labels.values())
    seen: Counter[tuple[str, str]] = Counter()
    keys = {}
    for segm in sorted(labels):
        look = labels[segm]
        seen[look] += 1
        keys[segm] = f"{look[0]} {look[1]}" + (f" #{seen[look]}" if looks[look] > 1 else "")
    return keys


def picture_keys(shown: Sequence[tuple[int, str, str]], labels: Mapping[int, tuple[str, str]],
                 keys: Mapping[int, str]) -> dict[int, ObjectLabel]:
    """Each object a prompt picture shows, keyed as the workspace object it depicts: the one that looks the same
    (shape and texture), else the only one of its shape; each workspace object at most once per picture.
    One that depicts none (a definition's example) keeps a prompt_ key."""
    taken: set[int] = set()
    out = {}
    for number, (segm, shape, texture) in enumerate(shown, start=1):
        same = [s for s, look in sorted(labels.items()) if look == (shape, texture) and s not in taken]
        if not same:
            shaped = [s for s, look in sorted(labels.items()) if look[0] == shape and s not in taken]
            same = shaped if len(shaped) == 1 else []
        key = keys[same[0]] if same else f"{PROMPT_KEY}{shape} {texture} {number}"
        if same:
            taken.add(same[0])
        out[segm] = ObjectLabel(key, shape, texture, 0.0)
    return out


def check_vocabulary(opened: Mapping[str, Any], shapes: Callable[[str], bool], textures: Callable[[str], bool]) -> None:
    """Refuse an episode whose objects the kit's vocabulary cannot name (a describer could not write them)."""
    looks = [(o["shape"], o["texture"]) for o in opened["objects"].values()]
    looks += [(o["shape"], o["texture"]) for a in opened["assets"] for o in a["objects"]]
    unknown = sorted({f"{s!r}" for s, _ in looks if not shapes(s)} | {f"{t!r}" for _, t in looks if not textures(t)})
    if unknown:
        raise VimaBenchError(f"The original's episode names objects the kit's vocabulary lacks: {', '.join(unknown)}")
