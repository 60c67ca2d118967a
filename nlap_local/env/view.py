"""The agent's side of an episode: the prompt and camera pictures without labels, its task's facts, and `step`."""

# An agent (a policy, a describer) holding an EpisodeView can look and act, never read the answer: there are
# no object labels, no spec and no poses here. What only the benchmark knows is `env.privileged`, handed
# explicitly to the few that may use it (ground truth, the baselines, the failure taxonomy).

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from nlap_local.env.actions import Action, StepResult

FRONT_VIEW, TOP_VIEW = "front", "top"
VIEWS = (FRONT_VIEW, TOP_VIEW)
OBJECT, SCENE = "object", "scene"  # a picture of one object alone, or of objects on the table
# What a prompt picture is for, as its task says (VIMA's placeholder names carry it; another bench maps its own).
MOVED = "moved"  # what the instruction moves ("dragged_obj", "swept_obj")
DESTINATION = "destination"  # where things go ("base_obj")
CONSTRAINT = "constraint"  # what must not be crossed or touched ("bounds", "constraint")
DEMONSTRATION = "demonstration"  # a definition or demonstration; its objects are not on the table
ARRANGEMENT = "arrangement"  # a scene or frame: objects of the table, in an arrangement to match or reach
ROLES = (MOVED, DESTINATION, CONSTRAINT, DEMONSTRATION, ARRANGEMENT)
NO_SEGMENT = 255  # the segmentation id of "nothing" (no object there) in every CameraImage
# VIMA's placeholder names say what a picture is for: "base_obj", "bounds", "demo_blicker_obj_1", "before_twist_1".
DESTINATION_PREFIXES = ("base",)
CONSTRAINT_PREFIXES = ("bounds", "constraint")
DEMONSTRATION_PREFIXES = ("demo_", "before_", "after_")


def vima_role(name: str, kind: str) -> str:
    """What a VIMA-Bench prompt picture is for (one of ROLES), read off its placeholder name and kind."""
    if name.startswith(DEMONSTRATION_PREFIXES):
        return DEMONSTRATION
    if kind == OBJECT and name.startswith(DESTINATION_PREFIXES):
        return DESTINATION
    if kind == OBJECT and name.startswith(CONSTRAINT_PREFIXES):
        return CONSTRAINT
    return MOVED if kind == OBJECT else ARRANGEMENT


@dataclass(frozen=True, eq=False)
class CameraImage:
    """One rendered view: rgb (H, W, 3) uint8, segm (H, W) uint8 instance ids (NO_SEGMENT = nothing)."""

    view: str
    rgb: np.ndarray
    segm: np.ndarray

    def rgb_chw(self) -> np.ndarray:
        """RGB channel-first (3, H, W), the layout of VIMA-Bench observations."""
        return np.ascontiguousarray(self.rgb.transpose(2, 0, 1))


@dataclass(frozen=True, eq=False)
class PromptPicture:
    """One image placeholder of the prompt as rendered: its name, kind, role, and its views."""

    name: str
    kind: str  # OBJECT or SCENE
    role: str  # one of ROLES
    views: Mapping[str, CameraImage]


@dataclass(frozen=True, eq=False)
class PromptView:
    """The prompt: `text` keeps one `{name}` token per picture; `pictures` in reading order."""

    text: str
    pictures: tuple[PromptPicture, ...]

    def picture(self, name: str) -> PromptPicture:
        """The picture for placeholder `name`."""
        for picture in self.pictures:
            if picture.name == name:
                return picture
        raise KeyError(name)


@dataclass(frozen=True)
class TaskFacts:
    """What an agent may know of the task an episode comes from (all of it public: the benchmark's docs say it)."""

    task: str  # the kit's task id
    primitive: str  # env.actions.PICK_AND_PLACE or SWEEP
    step_budget: int  # actions the agent gets
    rotates: bool  # success depends on the objects' yaw (describers report rotations)
    example_task: str  # whose in-context example the paper shows: the task's own, or a similar known task's
    # The instruction moves objects no picture shows ("all objects with the same texture as ...").
    moves_unnamed: bool = False
    # The destination is named in words ("into the purple swirl object"): any object's position is one.
    places_unnamed: bool = False


class EpisodeView(Protocol):
    """One running episode as an agent sees it (the kit's `tasks.views.KitView`, or another bench's)."""

    bench: str  # the episode source's name ("kit")
    task: str
    level: str
    seed: int
    facts: TaskFacts

    @property
    def prompt(self) -> PromptView: ...

    @property
    def result(self) -> StepResult:
        """The verdict so far (after the build: step 0)."""
        ...

    @property
    def steps_taken(self) -> int: ...

    @property
    def steps_left(self) -> int: ...

    def observe(self, views: Sequence[str] = VIEWS) -> dict[str, CameraImage]:
        """The current pictures of the workspace, by view."""
        ...

    def step(self, action: Action) -> StepResult:
        """Run one primitive and return the benchmark's verdict (a no-op once the episode is done)."""
        ...
