"""Run a plan's actions on an episode: each mapped to the table and stepped; and name why an episode failed."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from nlap_local.env.actions import Action, PlanarPose, StepResult
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
from nlap_local.perception.space import TablePoint, action_point, rotation_to_yaw_delta
from nlap_local.policy.parse import ParsedPlan, PlannedAction

if TYPE_CHECKING:
    from nlap_local.env.view import EpisodeView

# The fixed failure taxonomy, in the order a plan meets them.
NO_VALID_PLAN = "no_valid_plan"
PROGRAM_REJECTED = "program_rejected"  # code as policies: the sandbox refused the program before running it
PROGRAM_ERROR = "program_error"  # code as policies: the program failed while running (or hit a limit)
UNKNOWN_TARGET = "unknown_target_id"
OUT_OF_BOUNDS = "out_of_bounds"
NOTHING_PICKED = "nothing_picked"  # found by the benchmark's privileged audit (eval.audit) only
WRONG_OBJECT = "wrong_object_moved"  # ditto
BUDGET_EXHAUSTED = "step_budget_exhausted"
TASK_CHECK_FAILED = "task_check_failed"
BACKEND_ERROR = "backend_error"  # the model's server failed this episode (after retries); not the model's fault
REASONS = (NO_VALID_PLAN, PROGRAM_REJECTED, PROGRAM_ERROR, UNKNOWN_TARGET, OUT_OF_BOUNDS, NOTHING_PICKED, WRONG_OBJECT,
           BUDGET_EXHAUSTED, TASK_CHECK_FAILED, BACKEND_ERROR)


@dataclass(frozen=True)
class StepRecord:
    """One executed action: what was asked, where it went on the table, and what happened."""

    index: int
    planned: PlannedAction
    action: Action
    issues: tuple[str, ...]  # taxonomy codes met by this action (empty when it went as meant)
    moved: tuple[str, ...]  # keys of the objects that moved (the privileged audit says; none without it)
    type_mismatch: bool  # the plan's action_type differs from the task's primitive (not fatal)
    result: StepResult

    def to_dict(self) -> dict[str, Any]:
        a = self.action
        return {"index": self.index, "planned": self.planned.to_dict(), "issues": list(self.issues),
                "table": {"from": [round(a.start.x, 4), round(a.start.y, 4)],
                          "to": [round(a.end.x, 4), round(a.end.y, 4)], "yaw": round(a.end.yaw, 4)},
                "moved": list(self.moved), "type_mismatch": self.type_mismatch,
                "result": {"success": self.result.success, "failure": self.result.failure,
                           "reason": self.result.reason, "executed": self.result.executed}}


@dataclass(frozen=True)
class Outcome:
    """How the episode ended: success, else one taxonomy reason with the details behind it."""

    success: bool
    reason: str | None  # None on success
    detail: str
    steps: tuple[StepRecord, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {"success": self.success, "reason": self.reason, "detail": self.detail,
                "steps": [s.to_dict() for s in self.steps]}


@dataclass(frozen=True)
class Audited:
    """One action as the benchmark's privileged side saw it: the verdict, the taxonomy's issues, what moved."""

    result: StepResult
    issues: tuple[str, ...] = ()
    moved: tuple[str, ...] = ()  # keys of the objects that moved


class Audit(Protocol):
    """Steps an action on the episode and says what it did (eval.audit: probes and poses, privileged)."""

    def step(self, view: EpisodeView, action: Action, target: int | None) -> Audited: ...


def to_action(planned: PlannedAction) -> tuple[Action, bool]:
    """The planned action on the table (clipped into the action box) and whether clipping was needed."""
    start, end = _table_point(planned.start.x, planned.start.y), _table_point(planned.end.x, planned.end.y)
    clipped = start.clipped or end.clipped or not (planned.start.in_range and planned.end.in_range)
    yaw = rotation_to_yaw_delta(planned.rotation)
    return Action(PlanarPose(start.x, start.y, 0.0), PlanarPose(end.x, end.y, yaw)), clipped


def _table_point(x: float, y: float) -> TablePoint:
    """`action_point`, except that a point too far out to map (the camera maths overflows to NaN, e.g.
    x = 1e300) is first clamped into the space: the simulator never sees a non-finite position."""
    with np.errstate(all="ignore"):  # the overflow is expected here and handled below
        point = action_point(x, y)
    if math.isfinite(point.x) and math.isfinite(point.y):
        return point
    cx = min(max(x, 0.0), float(SPACE_WIDTH)) if not math.isnan(x) else SPACE_WIDTH / 2
    cy = min(max(y, 0.0), float(SPACE_HEIGHT)) if not math.isnan(y) else SPACE_HEIGHT / 2
    inside = action_point(cx, cy)
    return TablePoint(inside.x, inside.y, clipped=True)


@dataclass
class Actuator:
    """How a policy acts on an episode: each planned action mapped to the table, stepped through `audit` where
    the benchmark gives one (else straight on the view), recorded, and passed to `on_step`."""

    view: EpisodeView
    audit: Audit | None = None
    on_step: Callable[[StepRecord], None] | None = None

    def act(self, index: int, planned: PlannedAction, id_to_segm: Mapping[int, int]) -> StepRecord:
        """Run one planned action (the plan's `index`-th) and record what it did and which issues it met."""
        action, clipped = to_action(planned)
        issues = [OUT_OF_BOUNDS] if clipped else []
        target = id_to_segm.get(planned.target_object_id)
        if target is None:
            issues.append(UNKNOWN_TARGET)
        audited = self.audit.step(self.view, action, target) if self.audit else Audited(self.view.step(action))
        record = StepRecord(index, planned, action, (*issues, *audited.issues), audited.moved,
                            planned.action_type != self.view.facts.primitive, audited.result)
        if self.on_step:
            self.on_step(record)
        return record

    def execute(self, plan: ParsedPlan, id_to_segm: Mapping[int, int]) -> Outcome:
        """Step the plan's actions in order until success, failure or the step budget; then judge."""
        if not plan.valid:
            return Outcome(False, BACKEND_ERROR if plan.backend_failed else plan.failure or NO_VALID_PLAN,
                           plan.error or "the plan has no actions")
        records: list[StepRecord] = []
        for index, planned in enumerate(plan.actions):
            if self.view.result.done:
                break
            records.append(self.act(index, planned, id_to_segm))
        return judge(self.view, plan, records)


def judge(view: EpisodeView, plan: ParsedPlan, records: Sequence[StepRecord]) -> Outcome:
    """Success, or the first issue the plan met, else the budget, else the task's own check."""
    result = view.result
    if result.success:
        return Outcome(True, None, result.reason, tuple(records))
    for record in records:
        if record.issues:
            detail = f"action {record.index + 1}: {record.issues[0]}; the episode then: {result.reason}"
            return Outcome(False, record.issues[0], detail, tuple(records))
    budget = view.facts.step_budget
    if len(plan.actions) > budget or view.steps_taken >= budget:
        return Outcome(False, BUDGET_EXHAUSTED, f"{view.steps_taken} of {budget} steps used: {result.reason}",
                       tuple(records))
    return Outcome(False, TASK_CHECK_FAILED, result.reason or "the task's success check is not met",
                   tuple(records))
