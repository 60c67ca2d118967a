"""Plain data passed between the simulator and the task layer: poses, spawned objects, images, reports."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nlap_local.core.errors import NlapError


class SimError(NlapError):
    """The simulator could not do what was asked (unknown shape, a settle loop out of budget, ...)."""


class SettleBudgetError(SimError):
    """Objects were still moving when a settle loop used up its step budget."""


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by `yaw` about world +z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def quaternion_yaw(q: tuple[float, float, float, float] | np.ndarray) -> float:
    """The yaw (rotation about +z) of a quaternion (x, y, z, w), in (-pi, pi]."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


@dataclass(frozen=True)
class BodyPose:
    """A simulator body's pose: position (m) and orientation quaternion (x, y, z, w), PyBullet conventions
    (what `World.pose` reads; a task's spec uses the planar `tasks.spec.TablePose`)."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @classmethod
    def planar(cls, x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> BodyPose:
        """A pose from table coordinates and a yaw about +z."""
        return cls((float(x), float(y), float(z)), yaw_quaternion(yaw))

    @property
    def yaw(self) -> float:
        return quaternion_yaw(self.orientation)

    @property
    def xy(self) -> tuple[float, float]:
        return (self.position[0], self.position[1])


@dataclass(frozen=True)
class SimObject:
    """A spawned task object: its body id (as in segmentation) and what it was spawned as."""

    body_id: int
    shape: str
    texture: str
    size: tuple[float, float, float]
    scale: tuple[float, float, float]
    fixed: bool


@dataclass(frozen=True)
class ObjectSpawn:
    """What to spawn, where: the input of World.spawn_all and of scene prompt images."""

    shape: str
    texture: str
    pose: BodyPose
    size: tuple[float, float, float] | None = None
    scale: float | tuple[float, float, float] = 1.0


@dataclass(frozen=True)
class SettleReport:
    """How a settle loop ended: steps taken, whether every free object came to rest, who kept moving."""

    steps: int
    settled: bool
    moving: tuple[int, ...] = ()


@dataclass(frozen=True)
class Escape:
    """A task object that left the valid workspace box (`out_of_workspace`) or fell below the table (`fell`)."""

    body_id: int
    reason: str
    position: tuple[float, float, float]
