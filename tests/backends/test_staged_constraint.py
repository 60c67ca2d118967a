"""Constraints that tighten as the text is written (our planning modes) on SmolLM2's real tokenizer and model:
the grammar switches at each finished object, refuses what the rules forbid, and real decoding keeps them."""

from __future__ import annotations

from typing import Any

import pytest

from nlap_local.backends.protocol import Completion, GenerationRequest, Sampling, stream_completions
from nlap_local.policy.nlap import Planner, PlannerConfig
from nlap_local.policy.plan_rules import PlanRules
from nlap_local.tasks import get_task
from tests.policy.helpers import load_fixture

from .backend_helpers import require_module

TASK = "pick_in_order_then_restore"  # dragged 4 at (540, 233); bases 5 and 10; 6-9 other squares
TABLE = '{"matching": {"dragged_obj": 4, "base_obj_1": 5, "base_obj_2": 10}, '


def rules(anchor: str = "id", matching: str = "first") -> PlanRules:
    description, budget = load_fixture(TASK)
    return PlanRules.for_episode(description, get_task(TASK).facts, budget, anchor=anchor,
                                 matching=matching, reasoning="field")


def fed(backend: Any, text: str, plan_rules: PlanRules) -> Any:
    """A masker of the rules' constraint that has taken `text` token by token, as decoding would."""
    masker = backend.build_masker(plan_rules.constraint())
    for token in masker.tokens_of(text):
        masker.consume(token)
    return masker


def allows(backend: Any, masker: Any, piece: str) -> bool:
    token = masker.tokens_of(piece)
    assert len(token) == 1, piece
    return masker.allowed().permits(token[0])


def test_the_grammar_switches_when_the_table_closes_and_refuses_a_base(llama_backend: Any) -> None:
    require_module("llguidance")
    masker = fed(llama_backend, TABLE + '"reasoning": ["a"], "actions": [{"action_type": "pick_and_place", '
                 '"target_object_id": ', rules())
    assert masker.stages >= 1
    assert allows(llama_backend, masker, "4")
    assert not allows(llama_backend, masker, "5") and not allows(llama_backend, masker, "7")


def test_a_named_object_forces_its_centre(llama_backend: Any) -> None:
    masker = fed(llama_backend, TABLE + '"reasoning": ["a"], "actions": [{"action_type": "pick_and_place", '
                 '"target_object_id": 4, "rotation": 0, ', rules())
    forced = masker.text_of(masker.forced_tokens())
    assert forced.startswith('"from": {"x": 540, "y": 233}')


def test_a_second_pick_is_forced_to_start_where_the_first_put_the_object(llama_backend: Any) -> None:
    first = '{"action_type": "pick_and_place", "target_object_id": 4, "rotation": 0, ' \
            '"from": {"x": 540, "y": 233}, "to": {"x": 1534, "y": 562}}'
    masker = fed(llama_backend, TABLE + '"reasoning": ["a"], "actions": [' + first +
                 ', {"action_type": "pick_and_place", "target_object_id": 4, "rotation": 0, ', rules())
    forced = masker.text_of(masker.forced_tokens())
    assert forced.startswith('"from": {"x": 1534, "y": 562}')


def planner_request(condition: str, task: str = TASK) -> tuple[Planner, Any, GenerationRequest]:
    description, _budget = load_fixture(task)
    planner = Planner(None, PlannerConfig(condition, sampling=Sampling(max_tokens=700)))  # type: ignore[arg-type]
    prompt = planner.render(description, get_task(task).facts)
    return planner, prompt, planner.request(prompt)


# greedy SmolLM2 finishes its plan under both (pinned: a cut-off answer would be no test of the rules)
@pytest.mark.parametrize("condition", ["zero_shot+anchored+matching-first", "no_cot+anchored-point"])
def test_real_decoding_keeps_the_rules(llama_backend: Any, condition: str) -> None:
    _planner, prompt, request = planner_request(condition)
    completion: Completion = llama_backend.generate(request)
    assert completion.finish_reason == "stop", completion.text
    assert completion.validation_error is None, completion.text
    plan_rules = prompt.constraint.staging
    assert plan_rules.violation(completion.text) is None
    _table, actions = plan_rules.written(completion.text)
    for k, action in enumerate(actions):
        where = plan_rules.positions(actions[:k])[action["target_object_id"]]
        assert (action["from"]["x"], action["from"]["y"]) == where


def test_two_staged_episodes_decoded_together_each_keep_their_own_rules(default_model: Any) -> None:
    require_module("llama_cpp")
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.options import LocalOptions

    asked = [planner_request("zero_shot+anchored+matching-first", task)[1:] for task in (TASK, "visual_manipulation")]
    backend = LlamaCppBackend.from_entry(default_model, LocalOptions(sequences=2))
    try:
        done = dict(stream_completions(backend, [request for _, request in asked]))
    finally:
        backend.close()
    for index, (prompt, _) in enumerate(asked):
        completion = done[index]
        assert isinstance(completion, Completion)
        if completion.finish_reason != "length":
            assert completion.validation_error is None, completion.text
            assert prompt.constraint.staging.violation(completion.text) is None
