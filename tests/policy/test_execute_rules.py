"""Execution's own rules on a scripted episode: the mapping, the clipping flag, the records and the one reason."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import pytest

from nlap_local.env.actions import Action, PlanarPose, StepResult
from nlap_local.env.view import TaskFacts
from nlap_local.perception.space import action_point
from nlap_local.policy import execute as ex
from nlap_local.policy.parse import ParsedPlan, PlannedAction, SpacePoint
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW


@dataclass
class Scripted:
    """An episode whose verdicts are given in advance, one per step; it records the actions it got."""

    verdicts: list[StepResult]
    budget: int = 3
    primitive: str = "pick_and_place"
    actions: list[Action] = field(default_factory=list)
    result: StepResult = field(default_factory=lambda: StepResult(False, False, "0 of 1 goals achieved", 0))

    @property
    def facts(self) -> TaskFacts:
        return TaskFacts("scripted", self.primitive, self.budget, False, "scripted")

    @property
    def steps_taken(self) -> int:
        return len(self.actions)

    def step(self, action: Action) -> StepResult:
        self.actions.append(action)
        self.result = self.verdicts[len(self.actions) - 1]
        return self.result


def planned(target: int = 1, start: tuple[float, float] = (1000, 400), end: tuple[float, float] = (1100, 450),
            rotation: float = 90, kind: str = "pick_and_place") -> PlannedAction:
    return PlannedAction(kind, target, rotation, SpacePoint(*start), SpacePoint(*end))


def going(step: int) -> StepResult:
    return StepResult(False, False, "0 of 1 goals achieved", step)


DONE = StepResult(True, False, "all goals achieved", 1)
IDS = {1: 11, 2: 12}


def test_an_action_maps_both_points_and_turns_the_rotation_clockwise() -> None:
    action, clipped = ex.to_action(planned(rotation=90))
    start, end = action_point(1000, 400), action_point(1100, 450)
    assert action == Action(PlanarPose(start.x, start.y, 0.0), PlanarPose(end.x, end.y, -math.pi / 2))
    assert clipped is False


@pytest.mark.parametrize("start, end", [((1000, 400), (-1, 450)), ((1000, 1025), (1100, 450)),
                                        ((2049, 400), (1100, 450)), ((1000, 400), (1100, -0.5))])
def test_a_point_outside_the_space_is_clipped(start: tuple[float, float], end: tuple[float, float]) -> None:
    assert ex.to_action(planned(start=start, end=end))[1] is True


def test_a_point_in_the_space_but_off_the_action_box_is_clipped_into_it() -> None:
    action, clipped = ex.to_action(planned(start=(1000, 400), end=(1024, 1010)))
    assert clipped is True and action.end.x == pytest.approx(ACTION_LOW[0])
    action, clipped = ex.to_action(planned(start=(0, 0), end=(1100, 450)))
    assert clipped is True and (action.start.x, action.start.y) == pytest.approx((ACTION_HIGH[0], ACTION_LOW[1]))


@pytest.mark.parametrize("x, y, expect", [(1e300, 400, (2048.0, 400.0)), (-1e300, 400, (0.0, 400.0)),
                                          (1000, 1e300, (1000.0, 1024.0)), (1000, -1e300, (1000.0, 0.0)),
                                          (math.nan, 400, (1024.0, 400.0)), (1000, math.nan, (1000.0, 512.0))])
def test_a_point_too_far_to_map_is_clamped_into_the_space_first(x: float, y: float, expect: tuple[float, float]) -> None:
    point = ex._table_point(x, y)
    inside = action_point(*expect)
    assert (point.x, point.y, point.clipped) == (inside.x, inside.y, True)


def test_mapping_a_point_too_far_warns_nothing() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ex._table_point(1e300, 1e300).clipped


def test_a_mappable_point_is_mapped_as_it_is() -> None:
    assert ex._table_point(1000, 400) == action_point(1000, 400)
    assert ex._table_point(1024, 1010) == action_point(1024, 1010)


def test_act_records_the_issues_and_calls_back() -> None:
    view = Scripted([going(1), going(2)])
    seen: list[ex.StepRecord] = []
    actuator = ex.Actuator(view, on_step=seen.append)  # type: ignore[arg-type]
    record = actuator.act(4, planned(target=9, end=(1100, -5), kind="sweep"), IDS)
    assert record.index == 4 and record.planned == planned(target=9, end=(1100, -5), kind="sweep")
    assert record.issues == (ex.OUT_OF_BOUNDS, ex.UNKNOWN_TARGET) and record.moved == ()
    assert record.type_mismatch is True and record.result == going(1) and record.action == view.actions[0]
    assert seen == [record]
    clean = actuator.act(5, planned(target=2), IDS)
    assert clean.issues == () and clean.type_mismatch is False and seen == [record, clean]


def test_act_passes_the_segmentation_id_to_the_audit() -> None:
    class Audit:
        def __init__(self) -> None:
            self.calls: list[int | None] = []

        def step(self, view, action: Action, target: int | None) -> ex.Audited:
            self.calls.append(target)
            return ex.Audited(view.step(action), (ex.WRONG_OBJECT,), ("block",))

    audit = Audit()
    actuator = ex.Actuator(Scripted([going(1), going(2)]), audit=audit)  # type: ignore[arg-type]
    record = actuator.act(0, planned(target=2), IDS)
    assert audit.calls == [12] and record.issues == (ex.WRONG_OBJECT,) and record.moved == ("block",)
    assert actuator.act(1, planned(target=7), IDS).issues == (ex.UNKNOWN_TARGET, ex.WRONG_OBJECT)
    assert audit.calls == [12, None]


def test_a_plan_runs_until_the_episode_is_done() -> None:
    view = Scripted([going(1), DONE, going(3)])
    outcome = ex.Actuator(view).execute(ParsedPlan((), (planned(), planned(), planned())), IDS)  # type: ignore[arg-type]
    assert outcome.success and outcome.reason is None and outcome.detail == "all goals achieved"
    assert [s.index for s in outcome.steps] == [0, 1] and view.steps_taken == 2


def test_no_plan_runs_nothing_and_names_why() -> None:
    view = Scripted([])
    acting = ex.Actuator(view)  # type: ignore[arg-type]
    assert acting.execute(ParsedPlan((), (), "not valid JSON: x"), IDS) == ex.Outcome(
        False, ex.NO_VALID_PLAN, "not valid JSON: x")
    assert acting.execute(ParsedPlan((), ()), IDS) == ex.Outcome(False, ex.NO_VALID_PLAN, "the plan has no actions")
    assert acting.execute(ParsedPlan((), (), "no answer", backend_failed=True), IDS) == ex.Outcome(
        False, ex.BACKEND_ERROR, "no answer")
    assert acting.execute(ParsedPlan((), (), "refused", failure=ex.PROGRAM_REJECTED), IDS) == ex.Outcome(
        False, ex.PROGRAM_REJECTED, "refused")
    assert view.steps_taken == 0


def test_the_first_issue_of_the_first_step_that_met_one_is_the_reason() -> None:
    view = Scripted([going(1), going(2), going(3)])
    plan = ParsedPlan((), (planned(), planned(target=9, end=(1100, -5)), planned(target=8)))
    outcome = ex.Actuator(view).execute(plan, IDS)  # type: ignore[arg-type]
    assert outcome == ex.Outcome(False, ex.OUT_OF_BOUNDS,
                                 "action 2: out_of_bounds; the episode then: 0 of 1 goals achieved", outcome.steps)
    assert len(outcome.steps) == 3


def test_success_wins_over_the_issues_met_on_the_way() -> None:
    view = Scripted([going(1), DONE])
    plan = ParsedPlan((), (planned(target=9), planned()))
    outcome = ex.Actuator(view).execute(plan, IDS)  # type: ignore[arg-type]
    assert outcome.success and outcome.reason is None and outcome.steps[0].issues == (ex.UNKNOWN_TARGET,)


def test_the_budget_is_named_when_the_plan_or_the_steps_reach_it() -> None:
    failed = StepResult(False, True, "step budget of 2 used up", 2)
    view = Scripted([going(1), failed], budget=2)
    outcome = ex.Actuator(view).execute(ParsedPlan((), (planned(), planned())), IDS)  # type: ignore[arg-type]
    assert outcome == ex.Outcome(False, ex.BUDGET_EXHAUSTED, "2 of 2 steps used: step budget of 2 used up",
                                 outcome.steps)
    view = Scripted([StepResult(False, True, "'a' left the workspace", 1)], budget=2)
    long_plan = ParsedPlan((), (planned(), planned(), planned()))
    outcome = ex.Actuator(view).execute(long_plan, IDS)  # type: ignore[arg-type]
    assert outcome.reason == ex.BUDGET_EXHAUSTED and outcome.detail == "1 of 2 steps used: 'a' left the workspace"
    view = Scripted([StepResult(False, True, "'a' left the workspace", 1)], budget=2)
    exact = ParsedPlan((), (planned(), planned()))  # as many actions as the budget, one step used: not the budget
    outcome = ex.Actuator(view).execute(exact, IDS)  # type: ignore[arg-type]
    assert outcome == ex.Outcome(False, ex.TASK_CHECK_FAILED, "'a' left the workspace", outcome.steps)
    view = Scripted([going(1)], budget=2)
    outcome = ex.Actuator(view).execute(ParsedPlan((), (planned(),)), IDS)  # type: ignore[arg-type]
    assert outcome == ex.Outcome(False, ex.TASK_CHECK_FAILED, "0 of 1 goals achieved", outcome.steps)
    view = Scripted([going(1), StepResult(False, True, "", 2)], budget=3)
    outcome = ex.Actuator(view).execute(ParsedPlan((), (planned(), planned())), IDS)  # type: ignore[arg-type]
    assert outcome.reason == ex.TASK_CHECK_FAILED and outcome.detail == "the task's success check is not met"


def test_records_and_outcomes_serialize_what_they_hold() -> None:
    view = Scripted([going(1)])
    # every table value has a fifth decimal, so the rounding to four shows
    record = ex.Actuator(view).act(0, planned(target=9, end=(1090, 450), rotation=10), IDS)  # type: ignore[arg-type]
    assert record.to_dict() == {
        "index": 0, "planned": planned(target=9, end=(1090, 450), rotation=10).to_dict(), "issues": [ex.UNKNOWN_TARGET],
        "table": {"from": [0.4916, -0.0139], "to": [0.4564, 0.0308], "yaw": -0.1745},
        "moved": [], "type_mismatch": False,
        "result": {"success": False, "failure": False, "reason": "0 of 1 goals achieved", "executed": True}}
    outcome = ex.Outcome(False, ex.UNKNOWN_TARGET, "detail", (record,))
    assert outcome.to_dict() == {"success": False, "reason": ex.UNKNOWN_TARGET, "detail": "detail",
                                 "steps": [record.to_dict()]}


@dataclass
class ShiftingWorld:
    """The benchmark's side of a scripted episode: the probe's answer, and one object ("letter") that shifts
    by 8 mm during every step whatever the suction does (an object dropping onto the table)."""

    probed: int
    steps: int = 0

    def poses(self) -> dict[str, PlanarPose]:
        return {"letter": PlanarPose(0.4, 0.008 * self.steps, 0.0), "block": PlanarPose(0.5, 0.1, 0.0)}

    def probe(self, x: float, y: float) -> int:
        return self.probed

    def key_of(self, segm: int) -> str | None:
        return {11: "letter", 12: "block"}.get(segm)


class Stepping(Scripted):
    def __init__(self, world: ShiftingWorld) -> None:
        super().__init__([StepResult(False, False, "not done", 1)])
        self.world = world

    def step(self, action: Action) -> StepResult:
        self.world.steps += 1
        return super().step(action)


@pytest.mark.parametrize(("probed", "issue"), [(-1, ex.NOTHING_PICKED), (12, ex.WRONG_OBJECT), (11, None)])
def test_the_audit_names_a_pick_by_what_the_suction_touched_not_by_what_else_moved(probed: int,
                                                                                  issue: str | None) -> None:
    from nlap_local.eval.audit import PrivilegedAudit

    world = ShiftingWorld(probed)
    audited = PrivilegedAudit(world).step(Stepping(world), ex.to_action(planned(target=1))[0], 11)  # type: ignore[arg-type]
    assert audited.moved == ("letter",)
    assert audited.issues == ((issue,) if issue else ())
