"""llama.cpp backend on SmolLM2: schema-valid plans, determinism, prefix reuse, both reasoning modes."""

from __future__ import annotations

from typing import Any

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.constraint import OutputConstraint, ReasoningPrefix, with_reasoning_field
from nlap_local.backends.errors import ConstraintError
from nlap_local.backends.protocol import GenerationRequest, Sampling, prefix_order
from nlap_local.benchmarks.backends import SCENES, plan_schema

from .backend_helpers import IDS, planning_request


def test_constrained_plan_is_valid_and_deterministic(llama_backend: Any, plan_constraint: OutputConstraint) -> None:
    request = planning_request(plan_constraint)
    first, second = llama_backend.generate(request), llama_backend.generate(request)
    assert first.validation_error is None, first.text
    assert first.finish_reason == "stop"
    assert first.parsed is not None
    assert first.parsed.value["actions"][0]["target_object_id"] in IDS
    assert second.text == first.text


def test_cold_and_warm_cache_give_the_same_text(llama_backend: Any) -> None:
    request = planning_request(None, max_tokens=40)
    llama_backend.reset()
    cold = llama_backend.generate(request)
    warm = llama_backend.generate(request)
    assert cold.prompt_tokens_reused == 0 and cold.prompt_tokens_evaluated == cold.prompt_tokens
    assert warm.prompt_tokens_reused == warm.prompt_tokens - 1  # the last token is always evaluated again
    assert warm.text == cold.text


def test_prefix_shared_by_system_prompt_is_reused(llama_backend: Any) -> None:
    llama_backend.generate(planning_request(None, SCENES[0], max_tokens=4))
    other = llama_backend.generate(planning_request(None, SCENES[1], max_tokens=4))
    system_only = len(llama_backend.tokenize_prompt(GenerationRequest.chat("", system=planning_request(None).messages[0].content)))
    assert other.prompt_tokens_reused >= system_only - 8  # everything up to the scene text
    assert other.prompt_tokens_reused + other.prompt_tokens_evaluated == other.prompt_tokens


def test_free_reasoning_then_json_in_one_grammar(llama_backend: Any) -> None:
    constraint = OutputConstraint.from_schema(plan_schema(IDS, 1), reasoning=ReasoningPrefix(max_chars=120))
    request = planning_request(constraint, max_tokens=200)
    completion = llama_backend.generate(request)
    assert completion.validation_error is None, completion.text
    assert completion.parsed is not None and len(completion.parsed.reasoning) <= 120
    assert completion.text.count("```json\n") >= 1
    assert llama_backend.generate(request).text == completion.text


def test_reasoning_as_first_json_field(llama_backend: Any) -> None:
    schema = with_reasoning_field(plan_schema(IDS, 1), max_steps=2, max_step_chars=60)
    completion = llama_backend.generate(planning_request(OutputConstraint.from_schema(schema), max_tokens=200))
    assert completion.validation_error is None, completion.text
    assert completion.parsed is not None
    assert list(completion.parsed.value) == ["reasoning", "actions"]


def test_length_and_stop_strings_end_free_text(llama_backend: Any) -> None:
    request = planning_request(None, max_tokens=5)
    cut = llama_backend.generate(request)
    assert cut.finish_reason == "length" and cut.completion_tokens == 5
    full = llama_backend.generate(planning_request(None, max_tokens=60))
    word = full.text.split()[2]
    stopped = llama_backend.generate(GenerationRequest(request.messages, None, Sampling(max_tokens=60, stop=(word,))))
    assert stopped.finish_reason == "stop" and word not in stopped.text
    assert full.text.startswith(stopped.text)


def test_uncompilable_constraint_raises(llama_backend: Any) -> None:
    unsatisfiable = OutputConstraint.from_schema({"type": "object", "required": ["a"],
                                                  "properties": {"a": {"type": "integer", "minimum": 5, "maximum": 1}}})
    with pytest.raises(ConstraintError, match="cannot be compiled"):
        llama_backend.generate(planning_request(unsatisfiable))
    unsupported = OutputConstraint.from_schema({"not": {"type": "string"}})
    with pytest.raises(ConstraintError, match="not"):
        llama_backend.generate(planning_request(unsupported))


def test_prefix_order_groups_shared_prompts() -> None:
    a1, b1, a2, b2 = (GenerationRequest.chat(f"scene {i}", system=s) for i, s in enumerate("abab"))
    assert prefix_order([a1, b1, a2, b2]) == [0, 2, 1, 3]


def test_fast_forward_batches_forced_tokens_and_stays_valid(llama_backend: Any, plan_constraint: OutputConstraint,
                                                           default_model: ModelEntry) -> None:
    from nlap_local.backends.fetch import require_cached
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.options import LocalOptions

    assert llama_backend.fast_forward  # the default
    request = planning_request(plan_constraint)
    fast = llama_backend.generate(request)
    assert fast.forced_tokens > 0 and fast.validation_error is None, fast.text
    assert llama_backend.generate(request).text == fast.text
    assert llama_backend._llm.detokenize(list(fast.token_ids)).decode() == fast.text
    entry = default_model
    stepwise = LlamaCppBackend(entry, require_cached(entry), LocalOptions(fast_forward=False))
    try:
        slow = stepwise.generate(request)
    finally:
        stepwise.close()
    assert slow.forced_tokens == 0 and slow.validation_error is None, slow.text
    assert slow.parsed is not None and slow.parsed.value["actions"][0]["target_object_id"] in IDS
