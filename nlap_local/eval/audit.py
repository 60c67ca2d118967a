"""The failure taxonomy's privileged half: what an action touched and moved, read off the benchmark's poses."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from nlap_local.core.angles import wrap_angle
from nlap_local.env.actions import SWEEP, Action, PlanarPose
from nlap_local.env.privileged import Privileged
from nlap_local.env.source import OpenEpisode
from nlap_local.env.view import EpisodeView
from nlap_local.policy.execute import NOTHING_PICKED, WRONG_OBJECT, Actuator, Audited, StepRecord

MOVED = 0.005  # an object displaced by more than 5 mm ...
TURNED = 0.05  # ... or turned by more than about 3 degrees was moved by the action


class PrivilegedAudit:
    """Steps actions on an episode and classifies them (policy.execute.Audit): a pick whose suction touched
    nothing movable is nothing_picked, one that moved another object than its target wrong_object_moved."""

    def __init__(self, privileged: Privileged) -> None:
        self.privileged = privileged

    def step(self, view: EpisodeView, action: Action, target: int | None) -> Audited:
        sweep = view.facts.primitive == SWEEP
        grasped = None if sweep else self.privileged.probe(action.start.x, action.start.y)
        before = self.privileged.poses()
        result = view.step(action)
        after = self.privileged.poses()
        moved = tuple(k for k in before if _moved(before[k], after[k]))
        # A suction that touched nothing picked nothing, whatever else shifted meanwhile (on the original
        # VIMA-Bench, outline shapes left hanging by its reset drop onto the table during the first motion).
        if (not sweep and grasped == -1) or (not moved and not (result.executed and not sweep)):
            return Audited(result, (NOTHING_PICKED,), moved)
        if target is not None and self._wrong_object(target, grasped, moved, sweep):
            return Audited(result, (WRONG_OBJECT,), moved)
        return Audited(result, (), moved)

    def _wrong_object(self, target: int, grasped: int | None, moved: Sequence[str], sweep: bool) -> bool:
        if not sweep:
            return grasped != target
        return self.privileged.key_of(target) not in moved


def _moved(a: PlanarPose, b: PlanarPose) -> bool:
    return math.dist((a.x, a.y), (b.x, b.y)) > MOVED or abs(wrap_angle(b.yaw - a.yaw)) > TURNED


def actuator(episode: OpenEpisode, on_step: Callable[[StepRecord], None] | None = None) -> Actuator:
    """How a policy acts on an episode a bench opened: through the privileged audit where the bench has one."""
    audit = PrivilegedAudit(episode.privileged) if episode.privileged is not None else None
    return Actuator(episode.view, audit, on_step)
