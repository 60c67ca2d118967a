"""The closed loop (ours): each kind of feedback, how a model says it is done, every stop, stable ids, prefix
reuse, batching, records, and the perfect text at the open-loop ceiling on all 17 tasks."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from nlap_local.backends.protocol import GenerationRequest
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError
from nlap_local.eval.ceiling import run_row
from nlap_local.eval.rollout import EpisodeCell, run_episode, run_episodes
from nlap_local.perception.description import (
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)
from nlap_local.policy.closed_loop import moved_ids, stable_ids
from nlap_local.policy.execute import NO_VALID_PLAN, NOTHING_PICKED, TASK_CHECK_FAILED, WRONG_OBJECT
from nlap_local.policy.nlap import PlannerConfig, format_output
from nlap_local.policy.prompts import load_condition, prompt_hash
from nlap_local.tasks import TASK_IDS, get_task

TASK, SEED = "follow_order", 0  # two pick-and-places: the loop has a second round to plan
MODEL = "smollm2-135m-instruct-q4_1"  # a catalog id for the sweep's records; a scripted backend answers


def oracle_actions(task: str = TASK, seed: int = SEED) -> tuple[dict[str, Any], ...]:
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.perfect import oracle_plan
    from nlap_local.perception import describe

    kit = get_bench("kit")
    with kit.open(task, kit.levels(task)[0], seed) as opened:
        assert opened.privileged is not None
        description = describe(opened.view, privileged=opened.privileged)
        return oracle_plan(opened.privileged, description, opened.view.facts.primitive).actions


def answer(*actions: dict[str, Any]) -> str:
    return format_output(list(actions), ["step"], "field")


def rounds_of(replies: list[str], condition: str = "cot+closed", task: str = TASK, seed: int = SEED):
    backend = ScriptedBackend(replies)
    return run_episode(task, None, seed, backend, PlannerConfig(condition)), backend


def scene_objects(task: str, seed: int = SEED) -> tuple[ObjectDescription, ...]:
    from tests.sides import described

    t = get_task(task)
    with t.build(t.sample(seed, t.levels[0])) as episode:
        return described(t, episode).environment.objects


def scene_object(description: EpisodeDescription, object_id: int) -> ObjectDescription:
    return next(o for o in description.environment.objects if o.id == object_id)


# ---------------------------------------------------------------------------------------------- conditions


def test_closed_is_a_mode_of_ours_and_not_for_programs() -> None:
    condition = load_condition("cot+closed")
    assert condition.loop == "closed" and condition.ours and load_condition("cot").loop == "open"
    assert load_condition("cot+anchored+matching+closed").anchor == "id"
    with pytest.raises(ConfigError, match="closed loop"):
        load_condition("cap-cot+closed")
    assert prompt_hash("cot+closed", TASK) != prompt_hash("cot", TASK)


def test_the_first_prompt_says_only_the_first_action_runs_and_the_open_loop_prompt_is_untouched() -> None:
    actions = oracle_actions()
    closed, backend = rounds_of([answer(*actions), answer(actions[1])])
    open_run, open_backend = rounds_of([answer(*actions)], condition="cot")
    first, second = backend.requests
    note = "Only the first action of your plan runs now"
    assert note in first.messages[1].content and note not in open_backend.requests[0].messages[1].content
    assert first.messages[1].content.startswith(open_backend.requests[0].messages[1].content.rstrip())
    # round 2 continues the same conversation: the first answer, then the feedback
    assert [m.role for m in second.messages] == ["system", "user", "assistant", "user"]
    assert second.messages[:2] == first.messages[:2] and second.messages[2].content == answer(*actions)
    assert closed.outcome.success and open_run.outcome.success and len(closed.rounds) == 2
    assert [r.step.planned.to_dict() for r in closed.rounds] == [s.planned.to_dict() for s in open_run.outcome.steps]


# ---------------------------------------------------------------------------------------- feedback kinds


def test_feedback_after_a_move_as_meant_shows_where_the_object_is_now() -> None:
    first, second = oracle_actions()
    run, backend = rounds_of([answer(first, second), answer(second)])
    feedback = backend.requests[1].messages[-1].content
    moved = first["target_object_id"]
    now = scene_object(run.rounds[1].description, moved)
    assert f"What happened: it moved object {moved} as meant." in feedback
    assert f"Object {moved} ({now.texture} {now.shape}) moved and is now at ({now.position.x}, {now.position.y})" \
        in feedback
    assert "OBJECTS IN THE ENVIRONMENT:\n" + run.rounds[1].description.environment.objects[0].to_text() in feedback
    assert "1 action left" not in feedback and "actions left" in feedback and "empty list of actions" in feedback


def empty_spot(objects: tuple[ObjectDescription, ...]) -> dict[str, int]:
    """A reachable point far from every described object."""
    from nlap_local.perception.space import reachable_box

    x0, y0, x1, y1 = reachable_box()
    grid = [(x, y) for x in range(int(x0) + 40, int(x1) - 40, 40) for y in range(int(y0) + 40, int(y1) - 40, 40)]
    centres = [(o.position.x, o.position.y) for o in objects if o.position is not None]
    x, y = max(grid, key=lambda p: min((p[0] - c[0]) ** 2 + (p[1] - c[1]) ** 2 for c in centres))
    return {"x": x, "y": y}


def test_feedback_when_nothing_was_picked() -> None:
    task = "visual_manipulation"  # a missed pick does not end it: the loop goes on
    (first,) = oracle_actions(task)
    spot = empty_spot(scene_objects(task))
    miss = {**first, "from": spot}
    run, backend = rounds_of([answer(miss), answer(first)], task=task)
    feedback = backend.requests[1].messages[-1].content
    assert f"nothing was picked at ({spot['x']}, {spot['y']})" in feedback and "Nothing moved." in feedback
    assert run.rounds[0].step.issues == (NOTHING_PICKED,)
    assert run.outcome.success and len(run.rounds) == 2  # the second round's pick solved it


def test_feedback_when_another_object_moved() -> None:
    task = "visual_manipulation"
    (first,) = oracle_actions(task)
    other = next(o.id for o in scene_objects(task) if o.id != first["target_object_id"])
    # the point is the first object's, put down somewhere off the goal: it moves, not `other`
    wrong = {**first, "target_object_id": other, "to": empty_spot(scene_objects(task))}
    run, backend = rounds_of([answer(wrong), answer()], task=task)
    feedback = backend.requests[1].messages[-1].content
    assert f"it did not move object {other}, but another object" in feedback
    assert f"Object {first['target_object_id']} (" in feedback
    assert run.outcome.reason == WRONG_OBJECT


# ------------------------------------------------------------------------------------------------ stops


def test_an_empty_plan_says_done_and_stops_the_loop() -> None:
    first, _ = oracle_actions()
    run, backend = rounds_of([answer(first), answer()])
    assert len(backend.requests) == 2 and run.rounds[1].result.plan.done and run.rounds[1].step is None
    assert run.outcome.reason == TASK_CHECK_FAILED  # it stopped one action short
    assert json.loads(backend.requests[1].constraint.schema_json)["properties"]["actions"]["minItems"] == 0
    assert json.loads(backend.requests[0].constraint.schema_json)["properties"]["actions"]["minItems"] == 1
    from nlap_local.eval.transcript import captions

    # the GIF's captions: the start, the one action (its round), and the round that ran nothing
    lines = captions(run)
    assert len(lines) == 2 and "after action 1 (round 1)" in lines[1]
    assert lines[1].endswith("| round 2: said done | FAILED (task_check_failed)")


def test_an_answer_that_is_no_plan_stops_the_loop_and_is_the_reason() -> None:
    first, _ = oracle_actions()
    run, _ = rounds_of([answer(first), "not json"])
    assert run.outcome.reason == NO_VALID_PLAN and run.outcome.detail.startswith("round 2: not valid JSON")
    assert len(run.outcome.steps) == 1
    run, _ = rounds_of(["not json"])
    assert run.outcome.reason == NO_VALID_PLAN and run.outcome.steps == () and len(run.rounds) == 1


def test_the_step_budget_stops_the_loop() -> None:
    task = "visual_manipulation"
    (first,) = oracle_actions(task)
    budget = get_task(task).sample(SEED, "L1").step_budget
    stay = {**first, "to": first["from"]}  # picks the object and puts it back: never done
    run = run_episode(task, None, SEED, ScriptedBackend([answer(stay)], cycle=True), PlannerConfig("cot+closed"))
    assert len(run.rounds) == budget == len(run.outcome.steps) and not run.outcome.success
    assert run.llm_calls == budget and run.result.completion.completion_tokens == budget * len(answer(stay).split())


def test_self_consistency_in_every_round() -> None:
    first, second = oracle_actions()
    replies = [answer(first, second)] * 3 + [answer(second)] * 3
    run, backend = rounds_of(replies, condition="cot+closed+sc3")
    assert run.outcome.success and len(backend.requests) == 6 and run.llm_calls == 6


# --------------------------------------------------------------------------------------------- stable ids


def test_ids_stay_the_same_across_rounds_even_when_an_object_hides_or_appears() -> None:
    def obj(i: int, x: int) -> ObjectDescription:
        return ObjectDescription(i, "block", f"t{i}", Point(x, 100))

    def described(objects: list[ObjectDescription], bodies: dict[int, int]) -> EpisodeDescription:
        keys = {i: f"key{b}" for i, b in bodies.items()}
        return EpisodeDescription("p", (ImageDescription("dragged_obj", "object", (obj(1, 0),)),),
                                  ImageDescription("environment", "scene", tuple(objects)), bodies, {1: "key0", **keys})

    first = described([obj(2, 10), obj(3, 20), obj(4, 30)], {2: 20, 3: 30, 4: 40})
    # body 30 is hidden now, so the describer numbered body 40 as 3; body 50 is new
    now = described([obj(2, 11), obj(3, 31), obj(4, 60)], {2: 20, 3: 40, 4: 50})
    stable = stable_ids(first, now)
    assert [(o.id, o.position.x) for o in stable.environment.objects] == [(2, 11), (4, 31), (5, 60)]
    assert stable.id_to_segm == {2: 20, 4: 40, 5: 50} and stable.prompt_images == first.prompt_images
    assert stable.id_to_key[5] == "key50" and stable.id_to_key[4] == "key40"


# ------------------------------------------------------------------------------------- batching, records


def test_closed_loop_episodes_decoded_together_give_what_one_at_a_time_gives() -> None:
    def reply(request: GenerationRequest) -> str:  # the perfect text of whatever episode asks
        task = tasks_by_prompt[request.messages[1].content.split("INPUT\n", 1)[1][:80]]
        done = sum(m.role == "assistant" for m in request.messages)
        return answer(*plans[task][done:])

    plans = {task: oracle_actions(task) for task in ("follow_order", "rearrange")}
    tasks_by_prompt = {}
    for task in plans:
        run = run_episode(task, None, SEED, ScriptedBackend([answer(*plans[task])]), PlannerConfig("cot"))
        tasks_by_prompt[run.description[:80]] = task
    jobs = [(EpisodeCell(task, None, SEED), PlannerConfig("cot+closed")) for task in plans]
    alone = dict(run_episodes(jobs, ScriptedBackend(reply)))
    together = dict(run_episodes(jobs, ScriptedBackend(reply, sequences=2)))
    assert sorted(alone) == sorted(together) == [0, 1]
    for index in alone:
        a, b = alone[index], together[index]
        assert a.outcome.success and b.outcome.success and len(a.rounds) == len(plans[jobs[index][0].task])
        assert [r.result.completion.text for r in a.rounds] == [r.result.completion.text for r in b.rounds]


def test_a_closed_loop_sweep_records_its_rounds_and_is_labelled_ours(tmp_path: Path) -> None:
    from nlap_local.eval.compare import leaderboard
    from nlap_local.eval.report import load_results
    from nlap_local.eval.run import run_sweep
    from nlap_local.eval.sweep import SweepConfig

    first, second = oracle_actions()
    # closed: two rounds, each planning what is left; open: a plan that stops after the first action
    script = [answer(first, second), answer(second), answer(first)]
    config = SweepConfig(tasks=(TASK,), levels=("L1",), episodes=1, models=(MODEL,),
                         conditions=("cot+closed", "cot"), transcripts=True)
    run_sweep(config, tmp_path, progress=False, factory=lambda model: ScriptedBackend(script, model_id=model))
    records = {r["condition"]: r for r in load_results(tmp_path)[1]}
    closed, open_ = records["cot+closed"], records["cot"]
    assert closed["success"] and not open_["success"] and open_["reason"] == TASK_CHECK_FAILED
    assert closed["llm_calls"] == 2 and open_["llm_calls"] == 1 and closed["modes"]["loop"] == "closed"
    assert "loop" not in open_["modes"]
    transcript = json.loads((tmp_path / closed["transcript"]).read_text())
    assert [r["step"]["index"] for r in transcript["rounds"]] == [0, 1]
    assert transcript["rounds"][1]["message"].startswith("Action 1 ran:")
    from nlap_local.eval.html import episode_detail

    shown = episode_detail(tmp_path, 0, closed)["rounds"]  # what the report's viewer lists per round
    assert [r["issues"] for r in shown] == [[], []] and shown[1]["message"] == transcript["rounds"][1]["message"]
    table = leaderboard(list(records.values()))
    rows = {row[0]: row for row in table.rows}
    assert f"{MODEL} cot+closed (ours)" in rows and f"{MODEL} cot" in rows
    gain = table.header.index("closed - open (pts, 95 %)")  # closed 1 of 1, open 0 of 1
    assert rows[f"{MODEL} cot+closed (ours)"][gain].startswith("+100 [") and rows[f"{MODEL} cot"][gain] == ""


# ---------------------------------------------------------------------------------- the perfect text


@pytest.mark.parametrize("task", TASK_IDS)
def test_the_perfect_text_in_closed_loop_reaches_the_open_loop_ceiling(task: str) -> None:
    level, seeds = get_task(task).levels[0], (0, 1)
    for base, perfect in (("cot", "oracle"), ("cot", "described"), ("cot+anchored+matching", "described")):
        open_row = run_row(task, level, seeds, PlannerConfig(condition=base), perfect)
        closed_row = run_row(task, level, seeds, PlannerConfig(condition=base + "+closed"), perfect)
        assert closed_row.failed_seeds == open_row.failed_seeds, (base, perfect, closed_row.reasons)


def test_a_round_keeps_the_table_it_was_written_from() -> None:
    first, second = oracle_actions()
    run, _ = rounds_of([answer(first, second), answer(second)])
    moved = first["target_object_id"]
    before = scene_object(run.rounds[0].description, moved).position
    after = scene_object(run.rounds[1].description, moved).position
    assert before != after and replace(run.rounds[1].description, environment=run.rounds[0].description.environment) \
        .prompt_images == run.rounds[0].description.prompt_images


# ------------------------------------------------------------------------------------ moved, as the text shows it


def table_of(*objects: ObjectDescription) -> EpisodeDescription:
    return EpisodeDescription("", (), ImageDescription("environment", "scene", objects))


def block(object_id: int, x: int, y: int, width: int = 80, height: int = 60) -> ObjectDescription:
    return ObjectDescription(object_id, "block", "red", Point(x, y), Extent(width, height))


def test_a_neighbour_partly_hidden_by_what_was_put_down_did_not_move() -> None:
    before = table_of(block(1, 500, 500), block(2, 900, 500))
    # object 1 put down in front of object 2: 2's visible box shrinks and its centroid shifts inside its old box
    after = table_of(block(1, 880, 450), block(2, 925, 510, width=40))
    assert moved_ids(before, after, target=1) == [1]


def test_an_object_moved_far_away_counts_though_it_looks_smaller() -> None:
    before = table_of(block(1, 500, 500), block(2, 900, 500))
    after = table_of(block(1, 500, 500), block(2, 1900, 90, width=60, height=44))  # farther from the camera
    assert moved_ids(before, after, target=1) == [2]
    vanished = table_of(block(1, 500, 500))
    assert moved_ids(before, vanished, target=1) == [2]
