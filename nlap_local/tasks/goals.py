"""Goal bookkeeping and the common success/failure rules (spec 5.0), written against object poses only."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from nlap_local.tasks.spec import Goal, TablePose, Target

X_RANGE = (0.25, 0.75)
Y_RANGE = (-0.5, 0.5)


@dataclass(frozen=True)
class Point:
    """A resolved target: a table position and optionally the yaw to match."""

    x: float
    y: float
    yaw: float | None = None


def resolve(target: Target, initial: Mapping[str, TablePose]) -> Point:
    """Turn a Target into a point, reading `of` from the objects' settled poses after the build."""
    if target.of is None:
        return Point(target.x, target.y, target.yaw)
    ref = initial[target.of]
    yaw = None if target.yaw is None else ref.yaw + target.yaw
    return Point(ref.x + target.x, ref.y + target.y, yaw)


def yaw_error(a: float, b: float, symmetry: float | None) -> float:
    """|a - b| modulo the symmetry, folded into [0, sym/2]; 0 for symmetry 0/None (no check)."""
    if not symmetry:
        return 0.0
    d = (a - b) % symmetry
    return min(d, symmetry - d)


def pose_matches(pose: TablePose, point: Point, eps: float, rot_eps: float | None, symmetry: float | None) -> bool:
    """Strictly within eps in the plane and, where the point has a yaw, within rot_eps of it."""
    if math.hypot(pose.x - point.x, pose.y - point.y) >= eps:
        return False
    if point.yaw is None or rot_eps is None:
        return True
    return yaw_error(pose.yaw, point.yaw, symmetry) < rot_eps


def in_workspace(pose: TablePose) -> bool:
    """Inside the valid 2-D box (spec 1.1)."""
    return X_RANGE[0] <= pose.x <= X_RANGE[1] and Y_RANGE[0] <= pose.y <= Y_RANGE[1]


class GoalTracker:
    """Which goals are achieved; agent goals are tested phase by phase, oracle-only ones all together."""

    def __init__(self, goals: Sequence[Goal], initial: Mapping[str, TablePose]) -> None:
        self.goals = tuple(goals)
        self.points = tuple(tuple(resolve(t, initial) for t in g.targets) for g in self.goals)
        self.achieved = [False] * len(self.goals)

    def matches(self, index: int, pose: TablePose) -> bool:
        """Does `pose` satisfy goal `index` (any of its targets)?"""
        goal = self.goals[index]
        return any(pose_matches(pose, p, goal.eps, goal.rot_eps, goal.symmetry) for p in self.points[index])

    def phase(self) -> int | None:
        """The lowest phase with a pending agent goal, None when all agent goals are achieved."""
        pending = [g.phase for g, done in zip(self.goals, self.achieved, strict=True) if not done and not g.oracle_only]
        return min(pending) if pending else None

    def current(self, oracle: bool = False) -> list[int]:
        """Pending goals to work on now: oracle-only ones first (when asked), else the current phase."""
        if oracle:
            extra = [i for i, g in enumerate(self.goals) if g.oracle_only and not self.achieved[i]]
            if extra:
                return extra
        phase = self.phase()
        return [i for i, g in enumerate(self.goals)
                if not self.achieved[i] and not g.oracle_only and g.phase == phase]

    def update(self, poses: Mapping[str, TablePose], test: Sequence[int] | None = None) -> list[int]:
        """Test the current goals (or `test`) against `poses`; mark and return those achieved now."""
        indices = list(test) if test is not None else self.current() + [
            i for i, g in enumerate(self.goals) if g.oracle_only and not self.achieved[i]]
        hit = [i for i in indices if self.goals[i].zone is None and self.matches(i, poses[self.goals[i].obj])]
        for i in hit:
            self.achieved[i] = True
        return hit

    @property
    def done(self) -> bool:
        """All agent goals achieved."""
        return self.phase() is None

    def pending_objects(self) -> set[str]:
        """Objects of agent goals not yet achieved (checked for leaving the workspace)."""
        return {g.obj for g, done in zip(self.goals, self.achieved, strict=True) if not done and not g.oracle_only}


def distractor_violation(tracker: GoalTracker, distractors: Sequence[str], poses: Mapping[str, TablePose],
                         with_yaw: bool = False, margin: float = 0.0) -> str | None:
    """The two-sided distractor rule over every agent goal: a reason string, or None if it holds.

    `margin` widens the tolerance (the generator uses it to reject layouts that start too close).
    """
    for d in distractors:
        dp = poses[d]
        for i, goal in enumerate(tracker.goals):
            if goal.oracle_only or goal.zone is not None:
                continue
            for point in tracker.points[i]:
                if math.hypot(dp.x - point.x, dp.y - point.y) < goal.eps + margin:
                    return f"distractor '{d}' is at the target of '{goal.obj}'"
            op = poses[goal.obj]
            rot = goal.rot_eps if with_yaw else None
            if op is not dp and pose_matches(op, Point(dp.x, dp.y, dp.yaw if with_yaw else None), goal.eps + margin,
                                             rot, goal.symmetry):
                return f"'{goal.obj}' was put onto distractor '{d}'"
    return None


def left_workspace(keys: set[str] | Sequence[str], poses: Mapping[str, TablePose]) -> str | None:
    """A reason if any of the objects is outside the valid box."""
    for key in sorted(keys):
        if not in_workspace(poses[key]):
            return f"'{key}' left the workspace"
    return None
