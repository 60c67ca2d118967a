"""Batch-invariant decoding (llama.cpp, SmolLM2): a request's text is the same at 1 or 9 sequences in flight
(8 or 16 rows a step), beside any neighbours and in any order, and a conversation's next round reused from
its slot gives a cold start's text. In the default mode the same requests gave 3 of 7 texts that differ at
K = 9 from K = 1 (measured 2026-12-24), so these comparisons can fail."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import pytest

from nlap_local.backends.batch_decode import prefill_cuts, step_rows, step_window
from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.protocol import Completion, GenerationRequest, Message, stream_completions
from nlap_local.benchmarks.backends import SCENES

from .backend_helpers import planning_request, require_module

KS = (1, 9)


def test_every_step_has_a_multiple_of_eight_rows_and_prefills_end_at_fixed_cuts() -> None:
    assert [step_rows(k) for k in (1, 7, 8, 9, 16, 17, 64)] == [8, 8, 8, 16, 16, 24, 64]
    # a step's rows: the running slots, the idle ones between them, then enough streams to fill the tile
    assert step_window([0], 8, invariant=True) == list(range(0, 8))  # one sequence, seven padding streams
    assert step_window([5, 3], 16, invariant=True) == list(range(3, 11))
    assert step_window([14, 15], 16, invariant=True) == list(range(8, 16))  # never past the streams there are
    assert step_window([0, 9], 16, invariant=True) == list(range(0, 16))
    assert step_window([4, 2], 16, invariant=False) == [2, 4]  # the default mode: the running slots in order
    assert prefill_cuts(0, 130, 64) == [(0, 64), (64, 128), (128, 130)]
    assert prefill_cuts(70, 130, 64) == [(70, 128), (128, 130)]  # a reused prefix ends mid-piece
    assert prefill_cuts(128, 128, 64) == []


@pytest.fixture(scope="module")
def invariant(default_model: ModelEntry) -> Iterator[dict[int, Any]]:
    """SmolLM2 in batch-invariant mode at each K."""
    require_module("llama_cpp")
    require_module("llguidance")
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.options import LocalOptions

    backends = {k: LlamaCppBackend.from_entry(default_model, LocalOptions(sequences=k, n_ctx=2048,
                                                                          batch_invariant=True))
                for k in KS}
    yield backends
    for backend in backends.values():
        backend.close()


def requests(constraint: OutputConstraint) -> list[GenerationRequest]:
    """Constrained and free requests of different lengths, so sequences finish at different steps and slots
    go idle and are refilled mid-stream."""
    return [planning_request(constraint if i % 3 else None, SCENES[i % len(SCENES)], max_tokens=40 + 23 * i)
            for i in range(7)]


def texts(backend: Any, batch: list[GenerationRequest]) -> list[str]:
    out: dict[int, str] = {}
    for index, completion in stream_completions(backend, batch):
        assert isinstance(completion, Completion), completion
        out[index] = completion.text
    return [out[i] for i in range(len(batch))]


def test_a_requests_text_is_the_same_at_any_number_in_flight(invariant: dict[int, Any],
                                                             plan_constraint: OutputConstraint) -> None:
    batch = requests(plan_constraint)
    by_k = {}
    for k, backend in invariant.items():
        backend.reset()
        by_k[k] = texts(backend, batch)
    assert by_k[9] == by_k[1]
    assert len(set(by_k[1])) > 3 and all(by_k[1])  # real, different answers, not one text repeated


def test_neighbours_order_and_a_warm_prefix_change_no_text(invariant: dict[int, Any],
                                                         plan_constraint: OutputConstraint) -> None:
    batch = requests(plan_constraint)
    backend = invariant[9]
    backend.reset()
    together = texts(backend, batch)
    assert texts(backend, batch[::-1]) == together[::-1]  # other neighbours at every step, a held prefix
    for i in (0, 4):
        backend.reset()
        assert texts(backend, [batch[i]]) == [together[i]]  # alone, cold
    assert invariant[1].generate(batch[2]).text == together[2]  # one call, through the same fixed steps


def test_a_conversations_next_round_from_its_slot_gives_a_cold_starts_text(invariant: dict[int, Any],
                                                                           plan_constraint: OutputConstraint) -> None:
    backend = invariant[9]
    first = planning_request(plan_constraint, SCENES[0])
    backend.reset()
    answer = texts(backend, [first, planning_request(plan_constraint, SCENES[1])])[0]
    follow_up = replace(first, messages=(*first.messages, Message("assistant", answer),
                                         Message("user", "Action 1 ran. " + SCENES[1])))
    [(_, warm)] = list(stream_completions(backend, [follow_up]))
    assert isinstance(warm, Completion) and warm.prompt_tokens_reused > 0
    backend.reset()
    [(_, cold)] = list(stream_completions(backend, [follow_up]))
    assert isinstance(cold, Completion) and cold.prompt_tokens_reused == 0 and cold.text == warm.text
