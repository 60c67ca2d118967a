"""What only the benchmark knows about an episode: which object each segmentation id shows, poses, probes, the oracle."""

# Ground truth, the oracle and perfect-text baselines, the described-plan ceiling and the failure taxonomy
# (nothing_picked, wrong_object_moved) take it explicitly; no policy and no other describer ever does. A bench
# without it (a foreign one) still runs episodes: their failures then fall back to what the verdict says.

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from nlap_local.env.actions import Action, PlanarPose


@dataclass(frozen=True)
class ObjectLabel:
    """The truth about one object a picture shows: the episode's name for it, its shape, texture and yaw."""

    key: str  # "dragged", "base", "distractor_1", ...; objects only the prompt shows start with "prompt_"
    shape: str
    texture: str
    yaw: float  # rad about world +z (a prompt scene's: as drawn; the workspace's: now)


@dataclass(frozen=True)
class OracleAction:
    """One action of the oracle's solution and the object (segmentation id) it was meant for."""

    action: Action
    target: int


@dataclass(frozen=True)
class OracleRun:
    """The oracle solving a scratch copy of the episode: its actions and whether it succeeded."""

    actions: tuple[OracleAction, ...]
    success: bool
    reason: str


class Privileged(Protocol):
    """The benchmark's side of one running episode (the kit's `tasks.views.KitPrivileged`)."""

    def picture_labels(self, name: str) -> Mapping[int, ObjectLabel]:
        """Segmentation id -> label for every object prompt picture `name` shows, in the episode's order."""
        ...

    def scene_labels(self) -> Mapping[int, ObjectLabel]:
        """Segmentation id -> label (yaw as it is now) for every workspace object, in the episode's order."""
        ...

    def poses(self) -> Mapping[str, PlanarPose]:
        """Where every workspace object is now, by key, at its success reference point."""
        ...

    def probe(self, x: float, y: float) -> int:
        """The segmentation id a suction probe from above at table point (x, y) touches first (-1: nothing)."""
        ...

    def key_of(self, segm: int) -> str | None:
        """The key of the workspace object with segmentation id `segm`."""
        ...

    def oracle_run(self) -> OracleRun:
        """The privileged oracle's solution, found on a scratch copy (this episode is left as it is)."""
        ...
