"""Several completions through one llama.cpp context at once: a shared prompt prefix, one `llama_decode` per step."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

from nlap_local.backends.decode_loop import StepResult, TextCollector, finish_completion
from nlap_local.backends.errors import CONTEXT_HINT, BackendError, ContextWindowFull
from nlap_local.backends.guidance import TokenMasker
from nlap_local.backends.lookup import NgramDrafter, speculation_width
from nlap_local.backends.protocol import Completion, GenerationRequest, common_prefix_length

# A job: the request, its prompt tokens and its grammar masker (None: unconstrained).
Job = tuple[GenerationRequest, list[int], TokenMasker | None]

# Batch-invariant mode (docs/backends.md, "Batch-invariant decoding"). llama.cpp's CPU matrix products take a
# kernel path by the rows of a call (measured: 1 | 2-3 | 4 | 8, 16, 24, 32 rows give four classes of results
# for Q4_K_M), so every decode step has a multiple of ROW_TILE rows, at least ROW_TILE, each with logits; and
# a prompt's cells depend on where its prefill was cut, so prompts are evaluated in chunks that end at
# multiples of PREFILL_CUT positions, and a held prefix is reused only up to such a cut.
ROW_TILE = 8
PREFILL_CUT = 64
PAD_TOKEN = 0  # what a padding row decodes (any id: a row's result never depends on the other rows' content)


def step_rows(n_seq: int) -> int:
    """The rows of a batch-invariant decode step that spans `n_seq` slots: a multiple of ROW_TILE, at least
    ROW_TILE (so also the streams a batch-invariant context of `n_seq` slots has)."""
    return max(ROW_TILE, -(-n_seq // ROW_TILE) * ROW_TILE)


def step_window(running: list[int], streams: int, invariant: bool) -> list[int]:
    """The streams a decode step has a row in, in order. The default mode: the running slots. Invariant
    mode: one run of consecutive streams (llama.cpp decodes a batch over separate streams as one ubatch
    only when its sequence ids run consecutively), the running slots and the idle ones between them,
    widened to `step_rows` of that span inside the `streams` there are."""
    if not invariant:
        return sorted(running)
    low, high = min(running), max(running) + 1
    rows = step_rows(high - low)
    low = min(low, streams - rows)
    return list(range(low, low + rows))


def invariant_reuse(own: int, prefilled: int, held: int) -> tuple[int, int]:
    """What an invariant-mode prompt may reuse of the tokens it shares with its slot's stream (`own`, of which
    a prefill wrote `prefilled`) and with the held prefix (`held`): only prefill-written cells, up to a cut."""
    return min(own, prefilled) // PREFILL_CUT * PREFILL_CUT, held // PREFILL_CUT * PREFILL_CUT


def prefill_cuts(start: int, end: int, cut: int) -> list[tuple[int, int]]:
    """The [from, to) pieces that evaluate positions start .. end - 1, each ending at a multiple of `cut`
    (or at `end`)."""
    pieces, at = [], start
    while at < end:
        stop = min(end, (at // cut + 1) * cut)
        pieces.append((at, stop))
        at = stop
    return pieces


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
    drafter: NgramDrafter | None = None  # speculating: its prompt and output, for draft lookups
    proposal: list[int] = field(default_factory=list)  # speculating: drafts looked up for the next step
    drafts: list[int] = field(default_factory=list)  # speculating: the guessed tokens the last step decoded


class MultiSequenceContext:
    """A llama.cpp context of `n_seq` slots, each sequence with its own KV stream of `n_ctx_seq` cells.

    `stream(jobs)` keeps up to `n_seq` requests decoding together (continuous batching): whenever a slot is
    free the next job joins, and every step decodes one token of each running sequence in one `llama_decode`
    (tokens a grammar forces are fed one a step, so every sequence has one row), in slot order: llama.cpp
    decodes a batch over separate streams as one ubatch only when its sequence ids run consecutively and
    each has as many tokens as the others, and cuts it into one ubatch per such run otherwise.

    With `invariant`, every step has a multiple of ROW_TILE rows, at least ROW_TILE (padding rows in idle
    slots, and with fewer than ROW_TILE slots in streams kept for padding only), and asks for every row's
    logits, and prompts are evaluated in chunks cut at fixed positions: a sequence's text is then the same at
    any `n_seq` and beside any other sequences.

    With `speculate` N, a step also decodes up to N guessed tokens of each sequence after its own: drafts
    looked up in its prompt and output (`lookup.NgramDrafter`). A guess is kept when it is the token the
    sequence picks from the row before it, so one step can take several tokens; the cells of the others are
    dropped. Every stream in the step gets as many rows as the others (`speculation_width`; llama.cpp would
    cut a step of unequal sequences into several ubatches), so an invariant step still has a multiple of
    ROW_TILE rows, and a kept guess's cells and the rows after it are what one-token steps would compute:
    the text is the same as without speculation.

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
                 n_batch: int = 512, invariant: bool = False, speculate: int = 0) -> None:
        import numpy as np

        if not 0 <= speculate < n_batch // step_rows(n_seq):  # a step's rows must fit one ubatch
            raise ValueError(f"speculate must be 0 .. {n_batch // step_rows(n_seq) - 1} at {n_seq} sequences")

        self._llama_cpp, self._np = llama_cpp, np
        self._vocab, self.n_vocab = vocab, n_vocab
        self.n_seq, self.n_ctx_seq, self._n_batch = n_seq, n_ctx_seq, n_batch
        self._detokenize = detokenize
        self.fast_forward, self.invariant, self.speculate = fast_forward, invariant, speculate
        # streams 0 .. n_seq - 1 are slots, then (invariant mode) streams that only ever hold padding rows
        self._streams = step_rows(n_seq) if invariant else n_seq
        self._hold_seq = self._streams
        self._cut = PREFILL_CUT if invariant else n_batch
        params = llama_cpp.llama_context_default_params()
        # a stream's cells: the window, and room for a step's guesses past an answer's last token
        self._cells = n_ctx_seq + speculate
        params.n_ctx, params.n_batch, params.n_ubatch = self._cells * (self._streams + 1), n_batch, n_batch
        params.n_seq_max, params.kv_unified = self._streams + 1, False
        params.n_threads = params.n_threads_batch = threads
        self._ctx = llama_cpp.llama_init_from_model(model, params)
        if not self._ctx:
            raise BackendError(f"llama.cpp could not create a context for {self._streams + 1} sequences of "
                               f"{self._cells} cells.")
        self._memory = llama_cpp.llama_get_memory(self._ctx)
        self._batch = llama_cpp.llama_batch_init(n_batch, 0, 1)
        self._held: list[int] = []  # the tokens the hold sequence has, in order
        self._kept: list[list[int]] = [[] for _ in range(self._streams)]  # each stream's tokens, in order
        self._prefilled = [0] * self._streams  # how many of them a prefill wrote (the rest: decode steps)
        self.rows = {"prefill": 0, "decode": 0, "padding": 0, "draft": 0}  # rows decoded since creation, by kind
        self.drafts_accepted = 0  # draft rows whose token the sequence then picked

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
                    if s.pending:  # tokens its grammar forced are still being fed
                        continue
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
        own = common_prefix_length(self._kept[seq], body)
        keep = common_prefix_length(self._held, body)
        if self.invariant:  # reuse only what a prefill wrote, up to a cut, so a cold start writes the same
            own, keep = invariant_reuse(own, self._prefilled[seq], keep)
        if own > keep:  # the slot goes on from its last request (a closed loop's next round)
            self._evaluate(body, own, seq)
            keep = own
        else:
            self._evaluate(body, keep, self._hold_seq)
            self._held = list(body)
            self._trim(seq, 0)
            # between streams llama.cpp copies a whole sequence (the data moves before the next decode)
            self._llama_cpp.llama_memory_seq_cp(self._memory, self._hold_seq, seq, -1, -1)
        self._kept[seq], self._prefilled[seq] = list(body), len(body)
        collector = TextCollector(self._detokenize, request, masker)
        return _Sequence(index, seq, request, prompt, masker, collector, picker, reused=keep,
                         admitted_at=admitted, pos=len(body), pending=[prompt[-1]],
                         drafter=NgramDrafter(prompt) if self.speculate else None)

    def _evaluate(self, tokens: list[int], start: int, seq: int) -> None:
        """Evaluate tokens[start:] into sequence `seq` (dropping what it held from `start` on), in pieces that
        end at multiples of the prefill cut."""
        self._trim(seq, start)
        for first, stop in prefill_cuts(start, len(tokens), self._cut):
            self.rows["prefill"] += stop - first
            self._decode_chunk([(t, first + i, seq, False) for i, t in enumerate(tokens[first:stop])])

    # -- decoding --------------------------------------------------------------------------------------------
    def _decode_step(self, active: list[_Sequence]) -> None:
        """Decode one pending token of every running sequence in one batch, in slot order (invariant mode:
        with padding rows in the idle streams of the step's window; speculating: `width` rows a sequence,
        its pending tokens, then guesses)."""
        by_slot = {s.seq: s for s in active}
        width = self._speculation_width(active) if self.speculate else 1
        items, pads = [], []
        for slot in step_window(list(by_slot), self._streams, self.invariant):
            s = by_slot.get(slot)
            if s is None:
                end = len(self._kept[slot])
                if end + width > self._cells:  # no cells left for padding rows: forget what the slot kept
                    self._trim(slot, 0)
                    self._kept[slot], self._prefilled[slot], end = [], 0, 0
                # only invariant steps pad, and they want every row; as many rows as each sequence has
                items += [(PAD_TOKEN, end + j, slot, True) for j in range(width)]
                pads.append((slot, end))
                continue
            certain = s.pending[:width]
            del s.pending[:width]
            # guesses only after the last pending token (the stream has cells for them past the window)
            guesses = width - len(certain)
            s.drafts = (s.proposal + [certain[-1]] * guesses)[:guesses] if guesses > 0 else []
            # logits where a token is picked: the last pending token's row and each guess's
            picks_from = len(certain) - 1 if not s.pending else len(certain) + len(s.drafts)
            s.logits_row = len(items) + len(certain) - 1
            for j, token in enumerate(certain + s.drafts):
                items.append((token, s.pos, slot, self.invariant or j >= picks_from))
                s.pos += 1
                self._kept[slot].append(token)
        self._decode_chunk(items)
        drafted = sum(len(s.drafts) for s in active)
        self.rows["padding"] += len(pads) * width
        self.rows["draft"] += drafted
        self.rows["decode"] += len(items) - len(pads) * width - drafted
        for slot, end in pads:
            self._trim(slot, end)

    def _speculation_width(self, active: list[_Sequence]) -> int:
        """Look up each sequence's drafts, and the rows each sequence gets this step."""
        for s in active:
            s.proposal = s.drafter.draft(self.speculate) if s.drafter is not None else []
        return speculation_width([len(s.pending) + len(s.proposal) for s in active], 1 + self.speculate)

    def _pick(self, s: _Sequence) -> bool:
        """Sample the sequence's next token from its logits row and take the tokens its grammar forces;
        True when it is finished. Speculating, the tokens taken that the step's guesses already decoded stay
        in its stream, and the row of the last of them picks again; the cells of the other guesses are
        dropped. So the picks, the forced tokens and the sampler's draws are those of one-token steps."""
        kept = 0
        while True:
            pointer = self._llama_cpp.llama_get_logits_ith(self._ctx, s.logits_row + kept)
            logits = self._np.ctypeslib.as_array(pointer, shape=(self.n_vocab,))
            token = s.picker.pick(logits, s.masker.allowed() if s.masker else None)
            s.first_token_at = s.first_token_at or time.perf_counter()
            result = self._take(s, token, bool(self._llama_cpp.llama_vocab_is_eog(self._vocab, token)))
            run = [token]
            if s.masker is not None and self.fast_forward and result is StepResult.CONTINUE:
                for forced in s.masker.forced_tokens():
                    result = self._take(s, forced, False)
                    s.collector.forced += 1
                    run.append(forced)
                    if result is not StepResult.CONTINUE:
                        break
            decoded = 0  # of the run, the tokens the step's guesses decoded in their places
            while decoded < len(run) and kept < len(s.drafts) and run[decoded] == s.drafts[kept]:
                decoded, kept = decoded + 1, kept + 1
            if decoded < len(run) or result is not StepResult.CONTINUE:
                s.pending = run[decoded:]
                break
        self.drafts_accepted += kept
        if kept < len(s.drafts):
            s.pos -= len(s.drafts) - kept
            del self._kept[s.seq][s.pos:]
            self._trim(s.seq, s.pos)
        s.drafts = []
        return result is not StepResult.CONTINUE

    @staticmethod
    def _take(s: _Sequence, token: int, is_eog: bool) -> StepResult:
        """Add a token to the sequence's answer (and to its draft history)."""
        if s.drafter is not None:
            s.drafter.extend((token,))
        return s.collector.step(token, is_eog)

    def _finish(self, s: _Sequence, backend: str, model: str) -> Completion:
        first = s.first_token_at or s.admitted_at
        return finish_completion(s.collector, s.request, backend, model, len(s.prompt), s.reused,
                                 first - s.admitted_at, time.perf_counter() - first)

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
        self._kept = [[] for _ in range(self._streams)]
        self._prefilled = [0] * self._streams

    def close(self) -> None:
        ctx, self._ctx = self._ctx, None
        if ctx:
            self._llama_cpp.llama_batch_free(self._batch)
            self._llama_cpp.llama_free(ctx)
