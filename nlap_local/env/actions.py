"""What an agent sends a benchmark and gets back: the two primitives, planar actions and the step verdict."""

from __future__ import annotations

from dataclasses import dataclass

PICK_AND_PLACE = "pick_and_place"
SWEEP = "sweep"
PRIMITIVES = (PICK_AND_PLACE, SWEEP)


@dataclass(frozen=True)
class PlanarPose:
    """A planar end-effector pose: table position (m) and yaw (rad)."""

    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Action:
    """One primitive call. pick_and_place: `start` = pick, `end` = place (the yaw difference turns the
    object); sweep: `start` = push start, `end` = push end (yaws ignored)."""

    start: PlanarPose
    end: PlanarPose


@dataclass(frozen=True)
class StepResult:
    """The benchmark's verdict after one action (or after the build: `step` 0)."""

    success: bool
    failure: bool
    reason: str
    step: int = 0
    executed: bool = True  # False when the primitive did nothing (failed pick, etc.)

    @property
    def done(self) -> bool:
        return self.success or self.failure
