"""Several completions through one llama.cpp context at once: a shared prompt prefix, one `llama_decode` per step."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

from nlap_local.backends.decode_loop import StepResult, TextCollector, finish_completion
from nlap_local.backends.errors import CONTEXT_HINT, BackendError, ContextWindowFull
from nlap_local.backends.guidance import TokenMasker
from nlap_local.backends.protocol import Completion, GenerationRequest, common_prefix_length

# A job: the request, its prompt tokens and its grammar masker (None: unconstrained).
Job = tuple[GenerationRequest, list[int], TokenMasker | None]


@dataclass
class _Sequence:
    """One request in flight: its llama.cpp sequence id, prompt, grammar, sampler and collected tokens."""

    index: int  # the job's place in the stream
    seq: int
    request: GenerationRequest
    prompt: list[int]
    masker: TokenMasker | None
    collector: TextCollector
    picker: Any
    reused: int  # prompt tokens it did not evaluate (they were held before it came)
    admitted_at: float
    pos: int = 0  # the KV position of its next token
    logits_row: int = -1  # where its logits are in the last decode's output
    first_token_at: float | None = None
    pending: list[int] = field(default_factory=list)  # tokens to decode at the next step


class MultiSequenceContext:
    """A llama.cpp context of `n_seq` slots, each sequence with its own KV stream of `n_ctx_seq` cells.

    `stream(jobs)` keeps up to `n_seq` requests decoding together (continuous batching): whenever a slot is
    free the next job joins, and every step decodes one token of each running sequence (plus the tokens its
    grammar forces) in one `llama_decode`.

    One more sequence holds the last admitted prompt (minus its last token). A new prompt evaluates only
    what it does not share with it, in that sequence, which is then copied into the new sequence's stream.
    So the system prompt and in-context example of a sweep's episodes are evaluated once, and stay held
    between calls, as the one-sequence path's cache does. A finished sequence's stream keeps its prompt and
    answer until its slot is reused, and a new prompt takes the free slot that shares most with it: when
    that is more than the held prefix (a closed loop's next round: the conversation so far, the answer
    included), it evaluates only the rest, in that slot. Streams are separate (not llama.cpp's unified
    cache) because attention then spans a sequence's own cells only: measured on 2 cores, a unified cache
    made a step of 8 sequences cost as much as 8 steps of one.
    """

    def __init__(self, llama_cpp: Any, model: Any, vocab: Any, n_vocab: int, n_ctx_seq: int, n_seq: int,
                 threads: int, detokenize: Callable[[list[int]], bytes], fast_forward: bool,
                 n_batch: int = 512) -> None:
        import numpy as np

        self._llama_cpp, self._np = llama_cpp, np
        self._vocab, self.n_vocab = vocab, n_vocab
        self.n_seq, self.n_ctx_seq, self._n_batch = n_seq, n_ctx_seq, n_batch
        self._detokenize = detokenize
        self.fast_forward = fast_forward
        self._hold_seq = n_seq  # sequence ids 0 .. n_seq - 1 are slots
        params = llama_cpp.llama_context_default_params()
        params.n_ctx, params.n_batch, params.n_ubatch = n_ctx_seq * (n_seq + 1), n_batch, n_batch
        params.n_seq_max, params.kv_unified = n_seq + 1, False
        params.n_threads = params.n_threads_batch = threads
        self._ctx = llama_cpp.llama_init_from_model(model, params)
        if not self._ctx:
            raise BackendError(f"llama.cpp could not create a context for {n_seq + 1} sequences of {n_ctx_seq} "
                               "cells.")
        self._memory = llama_cpp.llama_get_memory(self._ctx)
        self._batch = llama_cpp.llama_batch_init(n_batch, 0, 1)
        self._held: list[int] = []  # the tokens the hold sequence has, in order
        self._kept: list[list[int]] = [[] for _ in range(n_seq)]  # the tokens each slot's stream has, in order

    def stream(self, jobs: Iterable[Job], backend: str, model: str) -> Iterator[tuple[int, Completion | Exception]]:
        """(index in `jobs`, completion) for every job, in the order they finish (ContextWindowFull for a job
        too long for its slot). Jobs are drawn from the iterable only when one can start, so a caller may
        build each one just in time."""
        from nlap_local.backends.sampling import TokenPicker

        source = enumerate(jobs)
        active: list[_Sequence] = []
        free = list(range(self.n_seq))
        try:
            while True:
                while free:  # a free slot takes the next job at once
                    job = next(source, None)
                    if job is None:
                        break
                    index, (request, prompt, masker) = job
                    if len(prompt) + request.sampling.max_tokens > self.n_ctx_seq:
                        # this request's answer, not the stream's end: the other sequences go on
                        yield index, ContextWindowFull(
                            f"The prompt ({len(prompt)} tokens) plus max_tokens ({request.sampling.max_tokens}) "
                            f"exceeds the context window ({self.n_ctx_seq}).",
                            hint=CONTEXT_HINT)
                        continue
                    seq = max(free, key=lambda q: common_prefix_length(self._kept[q], prompt[:-1]))
                    free.remove(seq)
                    active.append(self._admit(index, seq, request, prompt, masker, TokenPicker(request.sampling)))
                if not active:
                    return
                self._decode_step(active)
                for s in list(active):
                    if self._pick(s):
                        active.remove(s)
                        free.append(s.seq)
                        free.sort()  # the stream keeps its tokens: a next round may go on from them
                        yield s.index, self._finish(s, backend, model)
        except BaseException:
            self.reset()  # half-done sequences must not be seen by the next call
            raise

    # -- admission -------------------------------------------------------------------------------------------
    def _admit(self, index: int, seq: int, request: GenerationRequest, prompt: list[int],
               masker: TokenMasker | None, picker: Any) -> _Sequence:
        """Put the prompt (but its last token) in the sequence's stream, evaluating only what neither the
        slot's own stream nor the held prefix already has; its last token is decoded with the next step's
        batch."""
        admitted = time.perf_counter()
        body = prompt[:-1]
        own, keep = common_prefix_length(self._kept[seq], body), common_prefix_length(self._held, body)
        if own > keep:  # the slot goes on from its last request (a closed loop's next round)
            self._trim(seq, own)
            self._decode([(t, own + i, seq, False) for i, t in enumerate(body[own:])])
            keep = own
        else:
            self._trim(self._hold_seq, keep)
            del self._held[keep:]
            self._decode([(t, keep + i, self._hold_seq, False) for i, t in enumerate(body[keep:])])
            self._held.extend(body[keep:])
            self._trim(seq, 0)
            # between streams llama.cpp copies a whole sequence (the data moves before the next decode)
            self._llama_cpp.llama_memory_seq_cp(self._memory, self._hold_seq, seq, -1, -1)
        self._kept[seq] = list(body)
        collector = TextCollector(self._detokenize, request, masker)
        return _Sequence(index, seq, request, prompt, masker, collector, picker, reused=keep,
                         admitted_at=admitted, pos=len(body), pending=[prompt[-1]])

    # -- decoding --------------------------------------------------------------------------------------------
    def _decode_step(self, active: list[_Sequence]) -> None:
        """Decode every sequence's pending tokens in one batch, each sequence's last one with logits."""
        items = []
        for s in active:
            last = len(s.pending) - 1
            items += [(t, s.pos + i, s.seq, i == last) for i, t in enumerate(s.pending)]
        rows = self._decode(items)
        for s, row in zip(active, rows, strict=True):
            s.pos += len(s.pending)
            self._kept[s.seq] += s.pending
            s.logits_row = row
            s.pending = []

    def _pick(self, s: _Sequence) -> bool:
        """Sample the sequence's next token from its logits row and take the tokens its grammar forces;
        True when it is finished."""
        pointer = self._llama_cpp.llama_get_logits_ith(self._ctx, s.logits_row)
        logits = self._np.ctypeslib.as_array(pointer, shape=(self.n_vocab,))
        token = s.picker.pick(logits, s.masker.allowed() if s.masker else None)
        s.first_token_at = s.first_token_at or time.perf_counter()
        result = s.collector.step(token, bool(self._llama_cpp.llama_vocab_is_eog(self._vocab, token)))
        s.pending = [token]
        if s.masker is not None and self.fast_forward and result is StepResult.CONTINUE:
            for forced in s.masker.forced_tokens():
                result = s.collector.step(forced, False)
                s.collector.forced += 1
                s.pending.append(forced)
                if result is not StepResult.CONTINUE:
                    break
        return result is not StepResult.CONTINUE

    def _finish(self, s: _Sequence, backend: str, model: str) -> Completion:
        first = s.first_token_at or s.admitted_at
        return finish_completion(s.collector, s.request, backend, model, len(s.prompt), s.reused,
                                 first - s.admitted_at, time.perf_counter() - first)

    def _decode(self, items: list[tuple[int, int, int, bool]]) -> list[int]:
        """Decode (token, position, sequence, wants logits) items; returns the output rows of the items that
        want logits, in their order. Past n_batch items, the ones that want logits are decoded last and
        together (a decode overwrites the previous one's logits), the others before them, n_batch at a time;
        each sequence's tokens keep their order."""
        if not items:
            return []
        if len(items) <= self._n_batch:  # the usual step: one decode for everything
            self._decode_chunk(items)
            return [i for i, item in enumerate(items) if item[3]]
        plain = [i for i in items if not i[3]]
        wanted = [i for i in items if i[3]]
        if len(wanted) > self._n_batch:
            raise BackendError(f"More than {self._n_batch} sequences want logits in one step.")
        for start in range(0, len(plain), self._n_batch):
            self._decode_chunk(plain[start: start + self._n_batch])
        if wanted:
            self._decode_chunk(wanted)
        return list(range(len(wanted)))

    def _decode_chunk(self, chunk: list[tuple[int, int, int, bool]]) -> None:
        llama_cpp, batch = self._llama_cpp, self._batch
        batch.n_tokens = len(chunk)
        for i, (token, pos, seq, logits) in enumerate(chunk):
            batch.token[i], batch.pos[i], batch.n_seq_id[i] = token, pos, 1
            batch.seq_id[i][0], batch.logits[i] = seq, logits
        code = llama_cpp.llama_decode(self._ctx, batch)
        if code != 0:
            raise BackendError(f"llama.cpp could not decode a batch of {len(chunk)} tokens "
                               f"(llama_decode returned {code}).",
                               hint="The KV cache may be full or fragmented: run fewer sequences at once, "
                                    "or lower max_tokens.")

    def _trim(self, seq: int, keep: int) -> None:
        """Drop a sequence's KV cells from position `keep` on."""
        if not self._llama_cpp.llama_memory_seq_rm(self._memory, seq, keep, -1):
            raise BackendError(f"llama.cpp could not trim sequence {seq} to {keep} tokens.")

    def reset(self) -> None:
        """Forget every sequence's KV state, the held prefix included."""
        self._llama_cpp.llama_memory_clear(self._memory, True)
        self._held.clear()
        self._kept = [[] for _ in range(self.n_seq)]

    def close(self) -> None:
        ctx, self._ctx = self._ctx, None
        if ctx:
            self._llama_cpp.llama_batch_free(self._batch)
            self._llama_cpp.llama_free(ctx)
