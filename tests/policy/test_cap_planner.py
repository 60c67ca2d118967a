"""The code-as-policies planner: its conditions and prompts, every way a program fails, classified, its records and
reports, and the perfect-text program at the NLaP perfect-text ceiling on all 17 tasks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.http_dialects import DIALECTS, constraint_fields
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.core.errors import ConfigError
from nlap_local.eval.ceiling import run_row
from nlap_local.eval.rollout import run_episode
from nlap_local.policy.cap.api import API_DOC
from nlap_local.policy.cap.planner import (
    CapPlanner,
    ProgramPrompt,
    leading_comments,
    load_cap_example,
    program_constraint,
    without_fences,
)
from nlap_local.policy.execute import PROGRAM_ERROR, PROGRAM_REJECTED, REASONS
from nlap_local.policy.nlap import Planner, PlannerConfig
from nlap_local.policy.policies import make_policy
from nlap_local.policy.prompts import load_condition, prompt_hash
from nlap_local.tasks import TASK_IDS, get_task

MODEL = "smollm2-135m-instruct-q4_1"  # a catalog id for the sweep's records; a scripted backend answers
SOLVES_SEED_0 = (  # visual_manipulation L1 seed 0: the red block and the bowl, matched by shape and texture
    "# Put the pictured object into the pictured container.\n"
    'item = match(images["dragged_obj_1"][0], scene)\n'
    'base = match(images["base_obj"][0], scene)\n'
    "pick_place(item.center, base.center)\n"
)


def episode(program: str, task: str = "visual_manipulation", condition: str = "cap-cot", seed: int = 0):
    backend = ScriptedBackend([program])
    return run_episode(task, None, seed, backend, PlannerConfig(condition)), backend


# ------------------------------------------------------------------------------------- conditions, prompts


def test_the_cap_conditions_are_ours_and_take_no_nlap_modes() -> None:
    for name in ("cap-cot", "cap-no_cot"):
        condition = load_condition(name)
        assert condition.policy == "cap" and condition.ours
    assert load_condition("cot").policy == "nlap" and not load_condition("cot").ours
    assert load_condition("cap-cot+sc3").samples == 3
    for modes in ("cap-cot+anchored", "cap-no_cot+matching"):
        with pytest.raises(ConfigError, match="writes a program"):
            load_condition(modes)


def test_cap_and_closed_loop_sweeps_load_their_models_with_room_for_their_prompts() -> None:
    from nlap_local.policy import closed_loop
    from nlap_local.policy.cap import planner as cap
    from nlap_local.policy.policies import context_window

    assert context_window(["cot", "no_cot+anchored"]) is None  # the paper's prompts fit the default 4096
    assert context_window(["cot", "cap-cot"]) == cap.CONTEXT == 8192
    assert context_window(["cap-cot", "cot+closed"]) == closed_loop.CONTEXT == 16384


def test_the_planner_follows_the_condition() -> None:
    assert type(make_policy(PlannerConfig("cap-cot"), ScriptedBackend([])).planner) is CapPlanner
    assert type(make_policy(PlannerConfig("cot"), ScriptedBackend([])).planner) is Planner
    assert type(make_policy(PlannerConfig("cot+closed"), ScriptedBackend([]))).__name__ == "ClosedLoop"
    with pytest.raises(ConfigError, match="not a code-as-policies condition"):
        CapPlanner(ScriptedBackend([]), PlannerConfig("cot"))
    with pytest.raises(ConfigError, match="reasoning mode"):
        CapPlanner(ScriptedBackend([]), PlannerConfig("cap-cot", reasoning_mode="prefix"))


def test_the_prompt_carries_the_api_the_example_program_and_the_budget() -> None:
    run, backend = episode(SOLVES_SEED_0)
    (request,) = backend.requests
    system, user = (m.content for m in request.messages)
    assert API_DOC in system and "comment lines" in system
    example = load_cap_example("visual_manipulation")
    assert example.description in user and example.output(True) in user
    assert user.index(example.output(True)) < user.index("INPUT") < user.index("OUTPUT:", user.index("INPUT"))
    budget = get_task("visual_manipulation").sample(0, "L1").step_budget
    assert f"Call pick_place or sweep at most {budget} times." in user
    assert request.constraint is program_constraint() and request.constraint.grammar is not None
    assert isinstance(run.result.prompt, ProgramPrompt) and run.result.prompt.limits.max_actions == budget


@pytest.mark.parametrize("condition", ["cap-cot", "cap-no_cot"])
@pytest.mark.parametrize("task", TASK_IDS)
def test_every_cap_condition_renders_every_task(task: str, condition: str) -> None:
    from tests.policy.helpers import load_fixture

    description, budget = load_fixture(task)
    prompt = CapPlanner(ScriptedBackend([]), PlannerConfig(condition)).render(description, get_task(task).facts)
    text = prompt.system + prompt.user
    assert "{{" not in text and "{%" not in text and "Undefined" not in text
    assert prompt.user.rstrip().endswith("OUTPUT:") and description.to_text() in prompt.user
    assert prompt.example_task == get_task(task).facts.example_task
    assert prompt.limits.max_actions == budget and f"at most {budget} time" in prompt.user


def test_without_cot_the_example_program_has_no_reasoning_comments() -> None:
    _, backend = episode(SOLVES_SEED_0, condition="cap-no_cot")
    user = backend.requests[0].messages[1].content
    example = load_cap_example("visual_manipulation")
    assert example.program in user and example.output(True) not in user and example.reasoning[0] not in user


def test_novel_tasks_borrow_the_papers_example_and_the_hash_covers_the_program() -> None:
    _, backend = episode("pick_place([1000, 500], [1000, 600])\n", task="follow_motion")
    assert load_cap_example("rearrange_then_restore").program in backend.requests[0].messages[1].content
    assert prompt_hash("cap-cot", "rotate") != prompt_hash("cot", "rotate")
    assert prompt_hash("cap-cot", "rotate") != prompt_hash("cap-no_cot", "rotate")


# ---------------------------------------------------------------------------------------- running programs


def test_a_program_that_solves_the_episode_succeeds_with_inferred_ids() -> None:
    run, _ = episode(SOLVES_SEED_0)
    assert run.outcome.success, run.outcome.detail
    assert run.result.plan.reasoning == ("Put the pictured object into the pictured container.",)
    (action,) = run.result.plan.actions
    assert action.target_object_id in run.result.prompt.description.scene_ids
    assert run.result.program["status"] == "ok" and run.result.program["actions"] == 1
    assert run.modes["policy"] == "cap" and run.constraint == {"enforced_by": "none", "rules": "none",
                                                               "grammar": "program"}


@pytest.mark.parametrize(("program", "reason", "rule", "words"), [
    ("import os\n", PROGRAM_REJECTED, "import", "line 1"),
    ("pick_place([1, 2], [3, 4]\n", PROGRAM_REJECTED, "syntax", "(syntax)"),
    ("x = scene[0].__class__\n", PROGRAM_REJECTED, "dunder", "line 1"),
    ("pick_place(nowhere, scene[0].center)\n", PROGRAM_REJECTED, "unknown_name", "nowhere"),
    ("x = 1\ny = scene[99]\n", PROGRAM_ERROR, "runtime", "line 2"),
    ("for i in range(9):\n    pick_place([1000, 500], [1000, 600])\n", PROGRAM_ERROR, "limit_actions", "line 2"),
    ("pick_place([1000, 500], 7)\n", PROGRAM_ERROR, "api_error", "to_xy"),
    ("x = len(scene)\n", "no_valid_plan", None, "neither pick_place nor sweep"),
])
def test_every_failing_program_is_classified(program: str, reason: str, rule: str | None, words: str) -> None:
    run, _ = episode(program)
    assert not run.outcome.success and run.outcome.reason == reason, run.result.plan.error
    assert run.result.program["rule"] == rule and words in run.result.plan.error
    assert reason in REASONS and run.result.plan.actions == ()
    assert run.outcome.steps == ()  # nothing ran on the table


def test_an_output_cut_at_max_tokens_says_so() -> None:
    backend = ScriptedBackend(["x = [" + "1, " * 40 + "2]\npick_place([1, 2], [3, 4])\n"])
    run = run_episode("visual_manipulation", None, 0, backend,
                      PlannerConfig("cap-cot", sampling=PlannerConfig().sampling.__class__(max_tokens=10)))
    assert run.outcome.reason == PROGRAM_REJECTED and "cut off at max_tokens" in run.result.plan.error


def test_a_markdown_fenced_reply_is_unwrapped_and_comments_are_the_reasoning() -> None:
    fenced = "```python\n" + SOLVES_SEED_0 + "```"
    assert without_fences(fenced) == SOLVES_SEED_0 and without_fences(SOLVES_SEED_0) == SOLVES_SEED_0
    assert without_fences("x = 1\n```") == "x = 1\n```"
    run, _ = episode(fenced)
    assert run.outcome.success
    assert leading_comments("#  a\n#\n\n# b\nx = 1\n# not this\n") == ("a", "b")


def test_self_consistency_votes_over_program_plans() -> None:
    wrong = "pick_place([10, 10], [20, 20])\n"
    backend = ScriptedBackend([wrong, SOLVES_SEED_0, SOLVES_SEED_0])
    run = run_episode("visual_manipulation", None, 0, backend, PlannerConfig("cap-cot+sc3"))
    assert run.result.vote is not None and run.result.vote.votes == 2 and run.outcome.success
    assert run.result.program["status"] == "ok" and run.modes["samples"] == 3


# -------------------------------------------------------------------------------- the constraint's kinds


def test_the_grammar_takes_every_example_with_its_reasoning_and_needs_a_comment_first() -> None:
    import llguidance

    from tests.policy.test_cap_grammar import ByteVocabulary, Checker

    grammar = Checker(llguidance, llguidance.LLTokenizer(llguidance.TokenizerWrapper(ByteVocabulary())),
                      program_constraint().grammar)
    for task in TASK_IDS:
        example = load_cap_example(task)
        assert grammar.accepts(example.output(True)), task
        assert not grammar.accepts(example.output(False)), task  # no reasoning: cap-no_cot still asks for it
    assert grammar.accepts(SOLVES_SEED_0) and not grammar.accepts("\n" + SOLVES_SEED_0)


def test_a_grammar_constraint_is_text_for_its_reader_and_nothing_for_a_server() -> None:
    constraint = program_constraint()
    assert constraint.parse("anything at all").value == "anything at all"
    assert set(constraint.to_dict()) == {"name", "grammar_sha256"} and constraint.lark_grammar() == constraint.grammar
    for dialect in DIALECTS:
        assert constraint_fields(dialect, constraint) == {}
    with pytest.raises(Exception, match="empty"):
        OutputConstraint.from_lark("  ")


def test_over_http_the_server_gets_no_grammar_and_the_record_says_so() -> None:
    from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend
    from tests.backends.fault_server import fault_stub

    fenced = "```python\n" + SOLVES_SEED_0 + "```"
    for dialect in ("json_schema", "gbnf"):
        with fault_stub([f"ok:{fenced}"]) as stub:
            backend = OpenAIHttpBackend(HttpConfig(stub.base_url, "m", dialect=dialect))
            run = run_episode("visual_manipulation", None, 0, backend, PlannerConfig("cap-cot"))
        (body,) = stub.bodies
        assert not {"response_format", "grammar"} & set(body)
        assert run.constraint == {"enforced_by": "none", "rules": "none", "grammar": "program"}
        assert run.outcome.success  # the fence was unwrapped and the program ran


# ------------------------------------------------------------------------------ the perfect-text ceiling


@pytest.mark.parametrize("task", TASK_IDS)
def test_the_perfect_text_program_reaches_the_nlap_ceiling(task: str) -> None:
    level, seeds = get_task(task).levels[0], (0, 1, 2)
    for perfect in ("oracle", "described"):
        nlap = run_row(task, level, seeds, PlannerConfig(condition="cot"), perfect)
        cap = run_row(task, level, seeds, PlannerConfig(condition="cap-cot"), perfect)
        # the same seeds fail (the described centres miss some twists): the program form loses and gains nothing
        assert cap.failed_seeds == nlap.failed_seeds, (perfect, cap.reasons, nlap.reasons)


# --------------------------------------------------------------------------------- sweeps and reports


def test_a_cap_sweep_records_reasons_and_reports_its_columns_as_ours(tmp_path: Path) -> None:
    from nlap_local.eval.compare import leaderboard
    from nlap_local.eval.report import load_results
    from nlap_local.eval.run import run_sweep
    from nlap_local.eval.sweep import SweepConfig

    replies = {"visual_manipulation": SOLVES_SEED_0, "rotate": "import os\n"}

    def reply(request) -> str:
        user = request.messages[-1].content
        return replies["rotate"] if "degrees" in user.split("INPUT", 1)[1] else replies["visual_manipulation"]

    config = SweepConfig(tasks=("visual_manipulation", "rotate"), levels=("L1",), episodes=1, models=(MODEL,),
                         conditions=("cot", "cap-cot"), transcripts=True)
    run_sweep(config, tmp_path, progress=False, factory=lambda model: ScriptedBackend(reply, model_id=model))
    records = load_results(tmp_path)[1]
    cap = {r["task"]: r for r in records if r["condition"] == "cap-cot"}
    assert cap["visual_manipulation"]["success"] and cap["rotate"]["reason"] == PROGRAM_REJECTED
    assert cap["rotate"]["modes"]["policy"] == "cap" and cap["rotate"]["constraint"]["grammar"] == "program"
    transcript = json.loads((tmp_path / cap["rotate"]["transcript"]).read_text())
    assert transcript["plan"]["program"]["rule"] == "import"
    table = leaderboard(records)
    rows = {row[0]: row for row in table.rows}
    assert f"{MODEL} cap-cot (ours)" in rows and f"{MODEL} cot" in rows
    # the program text is no NLaP plan: cot 0 of 2; cap-cot 1 of 2, and the difference has its own column
    gain = table.header.index("CaP - NLaP (pts, 95 %)")
    assert rows[f"{MODEL} cap-cot (ours)"][gain].startswith("+50 [") and rows[f"{MODEL} cot"][gain] == ""
