"""Our planning modes (anchored coordinates, the matching table, self-consistency): the rules they enforce as a
plan is written, the conditions that turn them on, the vote, and the perfect-text ceiling in every mode."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from jsonschema import Draft202012Validator

from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError, NlapError
from nlap_local.eval.ceiling import run_row
from nlap_local.policy.nlap import Planner, PlannerConfig, format_output
from nlap_local.policy.parse import ParsedPlan, PlannedAction, SpacePoint
from nlap_local.policy.partial_json import read_partial
from nlap_local.policy.plan_rules import PlanRules
from nlap_local.policy.prompts import load_condition, prompt_hash
from nlap_local.policy.vote import plan_key, vote
from nlap_local.tasks import TASK_IDS, get_task

from .helpers import load_fixture

MODES = ("zero_shot+anchored", "zero_shot+anchored-point", "zero_shot+matching", "zero_shot+matching-first",
         "cot+anchored+matching")


def rules_for(task: str, anchor: str = "id", matching: str = "none", reasoning: str = "field") -> PlanRules:
    description, budget = load_fixture(task)
    return PlanRules.for_episode(description, get_task(task).facts, budget, anchor=anchor,
                                 matching=matching, reasoning=reasoning)


def pnp(target: int, start: tuple[int, int], end: tuple[int, int]) -> dict[str, Any]:
    return {"action_type": "pick_and_place", "target_object_id": target, "rotation": 0,
            "from": {"x": start[0], "y": start[1]}, "to": {"x": end[0], "y": end[1]}}


def answer(rules: PlanRules, actions: list[dict[str, Any]], table: dict[str, Any] | None = None) -> str:
    return format_output(actions, ["step"], rules.reasoning, table=table, matching=rules.matching,
                         point_first=rules.anchor == "point")


def centre(rules: PlanRules, target: int) -> tuple[int, int]:
    return next((x, y) for i, x, y in rules.centres if i == target)


# -- the rules, on stored descriptions (pick_in_order_then_restore: dragged 4, bases 5 and 10, others 6-9)

def test_an_anchored_pick_starts_at_the_objects_centre_and_ends_at_a_described_position() -> None:
    rules = rules_for("pick_in_order_then_restore")
    good = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 5))])
    assert rules.constraint().check(good)[1] is None
    off_centre = answer(rules, [pnp(4, (centre(rules, 4)[0] + 5, centre(rules, 4)[1]), centre(rules, 5))])
    assert rules.constraint().check(off_centre)[1] is not None
    nowhere = answer(rules, [pnp(4, centre(rules, 4), (1000, 999))])
    assert rules.constraint().check(nowhere)[1] is not None


def test_a_second_pick_of_an_object_starts_where_the_plan_put_it() -> None:
    rules = rules_for("pick_in_order_then_restore")
    first = pnp(4, centre(rules, 4), centre(rules, 5))
    right = answer(rules, [first, pnp(4, centre(rules, 5), centre(rules, 10))])
    wrong = answer(rules, [first, pnp(4, centre(rules, 4), centre(rules, 10))])  # where it no longer is
    assert rules.violation(right) is None
    assert "action 2" in (rules.violation(wrong) or "")
    parsed, error = rules.constraint().check(wrong)
    assert parsed is None and error is not None and error.kind == "rules"


def test_point_first_writes_the_point_before_the_id_and_still_ties_them() -> None:
    rules = rules_for("pick_in_order_then_restore", anchor="point")
    text = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 5))])
    assert text.index('"from"') < text.index('"target_object_id"')
    assert rules.constraint().check(text)[1] is None
    swapped = answer(rules, [pnp(5, centre(rules, 4), centre(rules, 5))])  # 4's point, 5's id
    assert rules.constraint().check(swapped)[1] is not None


def test_the_table_decides_which_ids_may_move_and_where_to() -> None:
    rules = rules_for("pick_in_order_then_restore", matching="first")
    table = {"dragged_obj": 4, "base_obj_1": 5, "base_obj_2": 10}
    ok = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 5))], table)
    assert rules.constraint().check(ok)[1] is None
    base_moved = answer(rules, [pnp(5, centre(rules, 5), centre(rules, 10))], table)
    assert "action 1" in (rules.violation(base_moved) or "")
    unmatched_base = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 7))], table)  # 7 is no base of the table
    assert rules.violation(unmatched_base) is not None
    home = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 5)), pnp(4, centre(rules, 5), centre(rules, 4))],
                  table)  # back where it was: its own position is always a destination
    assert rules.violation(home) is None


def test_a_table_is_required_and_its_values_are_scene_ids_or_null() -> None:
    rules = rules_for("pick_in_order_then_restore", matching="after")
    schema = rules.table_schema()
    assert list(schema["properties"]) == ["dragged_obj", "base_obj_1", "base_obj_2"]
    assert schema["properties"]["dragged_obj"]["enum"] == [*rules.scene_ids, None]
    no_table = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 5))])
    assert rules.constraint().check(no_table)[1] is not None
    text = answer(rules, [pnp(4, centre(rules, 4), centre(rules, 5))], {"dragged_obj": 4, "base_obj_1": 5,
                                                                         "base_obj_2": 99})
    assert rules.constraint().check(text)[1] is not None  # 99 is no scene id


def test_tasks_that_move_unnamed_objects_allow_any_but_the_bases() -> None:
    rules = rules_for("same_shape", anchor="none", matching="first")
    table = {name: None for name in (p.name for p in rules.pictures)}
    base = rules.scene_ids[0]
    table[rules.pictures[0].name] = base
    targets, _ = rules.allowed(table, rules.positions(()))
    assert base not in targets and set(targets) == set(rules.scene_ids) - {base}


def test_scene_pictures_map_each_of_their_objects_and_their_positions_become_destinations() -> None:
    rules = rules_for("rearrange", matching="first")
    scene = next(p for p in rules.pictures if p.ids is not None)
    assert rules.places and scene.ids
    inner = rules.table_schema()["properties"][scene.name]
    assert list(inner["properties"]) == [str(i) for i in scene.ids]


def test_the_paper_conditions_are_untouched_and_our_modes_are_labelled() -> None:
    description, _budget = load_fixture("visual_manipulation")
    paper = Planner(ScriptedBackend(["x"]), PlannerConfig("cot")).render(description, get_task("visual_manipulation").facts)
    ours = Planner(ScriptedBackend(["x"]), PlannerConfig("cot+anchored+matching")).render(
        description, get_task("visual_manipulation").facts)
    assert paper.constraint.staging is None and ours.constraint.staging is not None
    assert "matching" not in paper.system and "not free numbers" not in paper.system
    assert "matching table" in ours.system and "not free numbers" in ours.system
    answer_text = ours.user[ours.user.index("OUTPUT:"):]
    assert answer_text.index('"reasoning"') < answer_text.index('"matching": {"dragged_obj_1"')  # table after it
    assert prompt_hash("cot", "visual_manipulation") != prompt_hash("cot+anchored", "visual_manipulation")


def test_condition_modifiers(tmp_path: Path) -> None:
    c = load_condition("cot+anchored-point+matching-after+sc5")
    assert (c.anchor, c.matching, c.samples, c.example) == ("point", "after", 5, "with_reasoning") and c.ours
    assert not load_condition("cot").ours
    with pytest.raises(NlapError, match="anchored"):
        load_condition("cot+anchred")  # suggests the closest modifier
    with pytest.raises(ConfigError, match="self-consistency"):
        load_condition("cot+sc99")
    (tmp_path / "conditions").mkdir()
    (tmp_path / "conditions" / "free.toml").write_text(
        'description = "d"\nexample = "with_reasoning"\nreasoning_mode = "prefix"\n')
    with pytest.raises(ConfigError, match="free text always comes first"):
        load_condition("free+matching-first", tmp_path)  # free text cannot come after the table
    assert load_condition("free+matching", tmp_path).matching == "after"


# -- reading a plan while it is written

def test_partial_json_reads_only_finished_values() -> None:
    text = '{"matching": {"a": 1}, "reasoning": ["say {x}", "b"], "actions": [{"t": 1}, {"t": 2'
    part = read_partial(text)
    assert part.fields == {"matching": {"a": 1}, "reasoning": ["say {x}", "b"]}
    assert part.open_key == "actions" and part.open_items == ({"t": 1},)
    assert read_partial('{"matching": {"a": 12').fields == {}
    assert read_partial('{"n": 12').fields == {}  # the digits may go on
    assert read_partial('{"n": 12, ').fields == {"n": 12}
    assert read_partial("no json").fields == {}


def test_refine_tightens_the_next_action_once_the_table_is_written() -> None:
    rules = rules_for("pick_in_order_then_restore", anchor="none", matching="first")
    assert rules.refine('{"matching": {"dragged_obj": 4, "base_') is None
    stage = rules.refine('{"matching": {"dragged_obj": 4, "base_obj_1": 5, "base_obj_2": 10}')
    assert stage is not None
    first = stage.schema["properties"]["actions"]["prefixItems"][0]
    assert first["properties"]["target_object_id"] == {"enum": [4]}
    assert first["properties"]["action_type"] == {"enum": ["pick_and_place"]}


# -- self-consistency

def plan(*targets: int, x: float = 100.0) -> ParsedPlan:
    return ParsedPlan((), tuple(PlannedAction("pick_and_place", t, 0, SpacePoint(x, 10), SpacePoint(x, 20))
                                for t in targets))


def test_the_vote_takes_the_most_frequent_valid_plan_and_the_earliest_on_a_tie() -> None:
    invalid = ParsedPlan((), (), "broken")
    assert vote([plan(1), plan(2), plan(2), invalid]).winner == 1
    assert vote([plan(1), plan(2)]).winner == 0
    assert vote([invalid, plan(3)]).winner == 1
    assert vote([invalid, invalid]).to_dict() == {"winner": 0, "votes": 0, "valid": 0, "samples": 2, "distinct": 0}
    assert plan_key(plan(1, x=100)) == plan_key(plan(1, x=105))  # the same grid cell
    assert plan_key(plan(1, x=100)) != plan_key(plan(1, x=200))


def seeded_replies(texts: dict[int, str]) -> Any:
    return lambda request: texts[request.sampling.seed % len(texts)]


def test_self_consistency_samples_n_seeded_answers_and_votes() -> None:
    description, _budget = load_fixture("visual_manipulation")
    rules = rules_for("visual_manipulation", anchor="none")
    a = answer(rules, [pnp(3, (1000, 300), (500, 300))])
    b = answer(rules, [pnp(4, (1000, 300), (500, 300))])
    backend = ScriptedBackend(seeded_replies({0: a, 1: b, 2: b}))
    result = Planner(backend, PlannerConfig("cot+sc3")).plan(description, get_task("visual_manipulation").facts)
    seeds = [r.sampling.seed for r in backend.requests]
    assert seeds == [0, 1, 2] and all(r.sampling.temperature == 0.7 for r in backend.requests)
    assert result.vote is not None and (result.vote.winner, result.vote.votes) == (1, 2)
    assert result.plan.actions[0].target_object_id == 4
    assert result.completion.completion_tokens == sum(len(t.split()) for t in (a, b, b))
    one = ScriptedBackend([a])
    single = Planner(one, PlannerConfig("cot+sc1")).plan(description, get_task("visual_manipulation").facts)
    assert one.requests[0].sampling.temperature == 0.0 and single.vote is None  # N = 1 is the greedy request


# -- the perfect-text ceiling: every mode expresses every plan the described-centre ceiling solves

@pytest.mark.parametrize("task", TASK_IDS)
def test_perfect_text_loses_nothing_in_any_mode(task: str) -> None:
    level = get_task(task).levels[0]
    seeds = (0, 1, 2)
    ceiling = run_row(task, level, seeds, PlannerConfig(condition="zero_shot"), "described")
    for condition in MODES:
        row = run_row(task, level, seeds, PlannerConfig(condition=condition), "described")
        lost = sorted(set(row.failed_seeds) - set(ceiling.failed_seeds))
        assert not lost, (condition, lost, dict(row.reasons))


def test_the_perfect_text_in_a_mode_carries_the_true_table() -> None:
    from nlap_local.eval.rollout import run_episode

    run = run_episode("pick_in_order_then_restore", None, 0, None, PlannerConfig("zero_shot+anchored+matching"),
                      perfect="described")
    assert run.outcome.success and run.result.plan.matching is not None
    assert json.loads(run.result.completion.text)["matching"] == run.result.plan.matching
    assert run.modes == {"anchor": "id", "matching": "after", "samples": 1}
    assert run.constraint == {"enforced_by": "none", "rules": "checked after"}
    Draft202012Validator.check_schema(run.result.prompt.constraint.schema)
