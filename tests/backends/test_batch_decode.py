"""llama.cpp with several sequences in one context (SmolLM2): every request answered once and valid, the same
texts on every run, requests drawn only when a slot frees, the shared prefix evaluated once, errors reset it."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.errors import ContextWindowFull
from nlap_local.backends.protocol import Completion, GenerationRequest, stream_completions
from nlap_local.benchmarks.backends import SCENES

from .backend_helpers import IDS, planning_request, require_module

SLOTS = 3


@pytest.fixture(scope="module")
def batched(default_model: ModelEntry) -> Iterator[Any]:
    """SmolLM2 with three sequences decoded together."""
    require_module("llama_cpp")
    require_module("llguidance")
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.options import LocalOptions

    backend = LlamaCppBackend.from_entry(default_model, LocalOptions(sequences=SLOTS))
    yield backend
    backend.close()


def requests(constraint: OutputConstraint, count: int = 5) -> list[GenerationRequest]:
    return [planning_request(constraint, SCENES[i % len(SCENES)], max_tokens=120 + 7 * i) for i in range(count)]


def texts(backend: Any, batch: list[GenerationRequest]) -> dict[int, Completion]:
    out: dict[int, Completion] = {}
    for index, completion in stream_completions(backend, batch):
        assert isinstance(completion, Completion) and index not in out
        out[index] = completion
    return out


def test_every_request_is_answered_once_under_its_constraint_and_runs_repeat(batched: Any,
                                                                             plan_constraint: OutputConstraint) -> None:
    batch = requests(plan_constraint)
    first = texts(batched, batch)
    assert sorted(first) == list(range(len(batch)))
    for index, completion in first.items():
        assert completion.finish_reason == "stop" and completion.validation_error is None, completion.text
        assert completion.parsed is not None and completion.parsed.value["actions"][0]["target_object_id"] in IDS
        assert completion.completion_tokens == len(completion.token_ids) <= batch[index].sampling.max_tokens
    batched.reset()  # a cold start gives the same texts: the schedule depends on token counts only
    again = texts(batched, batch)
    assert {i: c.text for i, c in again.items()} == {i: c.text for i, c in first.items()}


def test_a_request_is_drawn_only_when_a_slot_is_free(batched: Any, plan_constraint: OutputConstraint) -> None:
    drawn: list[int] = []

    def lazily() -> Iterator[GenerationRequest]:
        for i, request in enumerate(requests(plan_constraint)):
            drawn.append(i)
            yield request

    stream = stream_completions(batched, lazily())
    next(stream)
    assert drawn == list(range(SLOTS))  # every slot filled, nothing more until one frees
    rest = list(stream)
    assert len(rest) == 4 and len(drawn) == 5


def test_the_shared_prefix_is_evaluated_once_and_held_between_calls(batched: Any) -> None:
    batch = [planning_request(None, SCENES[i % len(SCENES)], max_tokens=6) for i in range(3)]
    system_only = len(batched.tokenize_prompt(GenerationRequest.chat("", system=batch[0].messages[0].content)))
    batched.reset()
    cold = texts(batched, batch)
    assert cold[0].prompt_tokens_reused == 0 and cold[0].prompt_tokens_evaluated == cold[0].prompt_tokens
    for later in (cold[1], cold[2]):
        assert later.prompt_tokens_reused >= system_only - 8  # everything up to the scene text
        assert later.prompt_tokens_reused + later.prompt_tokens_evaluated == later.prompt_tokens
    warm = texts(batched, batch[:1])  # the next call starts from the last prompt held
    assert warm[0].prompt_tokens_reused >= system_only - 8


def test_one_request_through_the_batch_context_matches_generate(batched: Any, plan_constraint: OutputConstraint) -> None:
    request = planning_request(plan_constraint)
    alone = next(iter(texts(batched, [request]).values()))
    assert alone.text == batched.generate(request).text


def test_a_too_long_request_fails_clearly_and_the_context_still_works(batched: Any,
                                                                      plan_constraint: OutputConstraint) -> None:
    too_long = planning_request(None, max_tokens=batched.n_ctx)
    answers = dict(stream_completions(batched, [planning_request(plan_constraint), too_long]))
    # that request's answer is the error; the one beside it is decoded as usual
    assert isinstance(answers[1], ContextWindowFull) and "exceeds the context window" in str(answers[1])
    assert isinstance(answers[0], Completion) and answers[0].text
    batch = requests(plan_constraint, 2)
    batched.reset()
    reference = texts(batched, batch)
    stream = stream_completions(batched, batch)
    next(stream)
    stream.close()  # a caller that stops early (an error, Ctrl-C) leaves no sequence behind
    assert {i: c.text for i, c in texts(batched, batch).items()} == {i: c.text for i, c in reference.items()}


def test_a_conversations_next_round_goes_on_from_its_slot(batched: Any, plan_constraint: OutputConstraint) -> None:
    from dataclasses import replace

    from nlap_local.backends.protocol import Message

    first = planning_request(plan_constraint, SCENES[0])
    batched.reset()
    answered = texts(batched, [first, planning_request(plan_constraint, SCENES[1])])
    # the next round: the conversation so far, the answer included, then new text (a closed loop's feedback)
    follow_up = replace(first, messages=(*first.messages, Message("assistant", answered[0].text),
                                         Message("user", "Action 1 ran. " + SCENES[1])))
    # another request between the rounds, so the held prefix is no longer this conversation's
    later = texts(batched, [planning_request(plan_constraint, SCENES[-1]), follow_up])
    conversation = answered[0].prompt_tokens + answered[0].completion_tokens
    assert later[1].prompt_tokens_reused >= conversation - 4  # only the turn's end and the new text evaluated
    assert later[1].prompt_tokens_reused + later[1].prompt_tokens_evaluated == later[1].prompt_tokens
    batched.reset()
    cold = texts(batched, [follow_up])[0]
    assert cold.prompt_tokens_reused == 0 and cold.text == later[1].text
