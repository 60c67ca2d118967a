"""Batch-invariant decoding (llama.cpp, SmolLM2): a request's text is the same at 1 or 9 sequences in flight
(8 or 16 rows a step), beside any neighbours and in any order, with guessed tokens a step or without, and a
conversation's next round reused from its slot gives a cold start's text. In the default mode the same
requests gave 3 of 7 texts that differ at K = 9 from K = 1 (measured 2026-12-24), so these comparisons can
fail; speculating there, the texts are valid, repeatable and guesses are kept."""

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


@pytest.fixture(scope="module")
def speculating(default_model: ModelEntry) -> Iterator[dict[str, Any]]:
    """SmolLM2 guessing up to 4 tokens a step: batch-invariant at K = 9, and in the default mode at K = 4."""
    from nlap_local.backends.llamacpp import LlamaCppBackend
    from nlap_local.backends.options import LocalOptions

    backends = {"invariant": LocalOptions(sequences=9, n_ctx=2048, batch_invariant=True, speculate=4),
                "fast": LocalOptions(sequences=4, n_ctx=2048, speculate=4)}
    loaded = {mode: LlamaCppBackend.from_entry(default_model, options) for mode, options in backends.items()}
    yield loaded
    for backend in loaded.values():
        backend.close()


def requests(constraint: OutputConstraint) -> list[GenerationRequest]:
    """Constrained and free requests of different lengths, so sequences finish at different steps and slots
    go idle and are refilled mid-stream."""
    return [planning_request(constraint if i % 3 else None, SCENES[i % len(SCENES)], max_tokens=24 + 16 * i)
            for i in range(7)]


@pytest.fixture(scope="module")
def one_at_a_time(invariant: dict[int, Any], plan_constraint: OutputConstraint) -> list[str]:
    """The requests' texts at K = 1, what every other way of decoding them must give (computed once: K = 1
    decodes 8 rows a step for one sequence, the slowest way)."""
    invariant[1].reset()
    return texts(invariant[1], requests(plan_constraint))


def texts(backend: Any, batch: list[GenerationRequest]) -> list[str]:
    out: dict[int, str] = {}
    for index, completion in stream_completions(backend, batch):
        assert isinstance(completion, Completion), completion
        out[index] = completion.text
    return [out[i] for i in range(len(batch))]


def test_a_requests_text_is_the_same_at_any_number_in_flight(invariant: dict[int, Any], one_at_a_time: list[str],
                                                             plan_constraint: OutputConstraint) -> None:
    invariant[9].reset()
    assert texts(invariant[9], requests(plan_constraint)) == one_at_a_time
    assert len(set(one_at_a_time)) > 3 and all(one_at_a_time)  # real, different answers, not one text repeated


def test_neighbours_order_and_a_warm_prefix_change_no_text(invariant: dict[int, Any], one_at_a_time: list[str],
                                                         plan_constraint: OutputConstraint) -> None:
    batch = requests(plan_constraint)
    backend = invariant[9]
    backend.reset()
    # in reverse: other neighbours at every step, and every prompt but the first on a held prefix
    assert texts(backend, batch[::-1]) == one_at_a_time[::-1]
    for i in (0, 4):
        backend.reset()
        assert texts(backend, [batch[i]]) == [one_at_a_time[i]]  # alone, cold
    assert invariant[1].generate(batch[2]).text == one_at_a_time[2]  # one call, through the same fixed steps


def test_a_conversations_next_round_from_its_slot_gives_a_cold_starts_text(invariant: dict[int, Any],
                                                                           plan_constraint: OutputConstraint) -> None:
    backend = invariant[9]
    first = planning_request(plan_constraint, SCENES[0], max_tokens=64)
    backend.reset()
    answer = texts(backend, [first, planning_request(plan_constraint, SCENES[1], max_tokens=64)])[0]
    follow_up = replace(first, messages=(*first.messages, Message("assistant", answer),
                                         Message("user", "Action 1 ran. " + SCENES[1])))
    [(_, warm)] = list(stream_completions(backend, [follow_up]))
    assert isinstance(warm, Completion) and warm.prompt_tokens_reused > 0
    backend.reset()
    [(_, cold)] = list(stream_completions(backend, [follow_up]))
    assert isinstance(cold, Completion) and cold.prompt_tokens_reused == 0 and cold.text == warm.text


def test_guessed_tokens_kept_or_dropped_leave_every_text_as_without_them(one_at_a_time: list[str],
                                                                         speculating: dict[str, Any],
                                                                         plan_constraint: OutputConstraint) -> None:
    batch = requests(plan_constraint)
    backend = speculating["invariant"]
    backend.reset()
    assert texts(backend, batch) == one_at_a_time
    rows, kept = backend.batch_rows(), backend.drafts_accepted()
    assert 0 < kept < rows["draft"]  # guesses were kept and guesses were dropped, their cells with them
    assert backend.generate(batch[3]).text == one_at_a_time[3]  # alone, other widths, a held prefix


def test_speculating_in_the_default_mode_gives_valid_repeatable_texts(speculating: dict[str, Any],
                                                                      plan_constraint: OutputConstraint) -> None:
    import json

    batch = requests(plan_constraint)
    backend = speculating["fast"]
    backend.reset()
    first = {i: c for i, c in stream_completions(backend, batch) if isinstance(c, Completion)}
    backend.reset()
    assert texts(backend, batch) == [first[i].text for i in range(len(batch))]
    finished = [c for i, c in first.items() if i % 3 and c.finish_reason == "stop"]
    assert finished  # constrained and done: a plan that parses, the grammar held on every kept guess
    assert all(isinstance(json.loads(c.text), dict) for c in finished)
    assert backend.drafts_accepted() > 0
