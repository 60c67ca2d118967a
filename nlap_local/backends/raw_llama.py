"""Raw llama.cpp, no kit code in the timed path: replays an episode's token work to time the machine's limit."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nlap_local.backends.errors import BackendError


@dataclass(frozen=True)
class RawTiming:
    """Seconds llama.cpp alone needs for one request's prompt and completion tokens."""

    prefill_seconds: float
    decode_seconds: float

    @property
    def total(self) -> float:
        return self.prefill_seconds + self.decode_seconds


class RawLlama:
    """The same GGUF in its own llama.cpp context, driven with `llama_decode` and an argmax per step.

    `replay` keeps the first `reused` prompt tokens of what it holds (as the kit's backend did), evaluates
    the rest of the prompt in n_batch chunks, then feeds the completion's tokens one at a time, reading the
    logits and taking their argmax each step: the work any greedy decoder must do for those tokens.
    """

    def __init__(self, path: Path, n_ctx: int, n_threads: int) -> None:
        import llama_cpp
        import numpy as np

        self._llama_cpp, self._np = llama_cpp, np
        self._llm = llama_cpp.Llama(str(path), n_ctx=n_ctx, n_threads=n_threads, n_threads_batch=n_threads,
                                    verbose=False)
        self._ctx = self._llm.ctx
        self._memory = llama_cpp.llama_get_memory(self._ctx)
        self._n_vocab = int(self._llm.n_vocab())
        self._n_batch = int(self._llm.n_batch)
        self._held = 0

    def replay(self, prompt: list[int], reused: int, completion: list[int], steps: int) -> RawTiming:
        """Time `prompt[reused:]` and `steps` greedy steps whose inputs are `completion` (a step per
        completion token; the last token produced is never fed back)."""
        llama_cpp = self._llama_cpp
        if reused > self._held:
            raise BackendError(f"Cannot reuse {reused} tokens: the raw context holds {self._held}.")
        if reused == 0:
            llama_cpp.llama_memory_clear(self._memory, True)
        else:
            llama_cpp.llama_memory_seq_rm(self._memory, 0, reused, -1)
        self._held = reused
        start = time.perf_counter()
        for i in range(reused, len(prompt), self._n_batch):
            self._decode(prompt[i: i + self._n_batch])
        self._argmax()
        prefilled = time.perf_counter()
        for token in completion[: max(steps - 1, 0)]:
            self._decode([token])
            self._argmax()
        return RawTiming(prefilled - start, time.perf_counter() - prefilled)

    def _decode(self, tokens: list[int]) -> None:
        llama_cpp = self._llama_cpp
        ids = (llama_cpp.llama_token * len(tokens))(*tokens)
        if llama_cpp.llama_decode(self._ctx, llama_cpp.llama_batch_get_one(ids, len(tokens))) != 0:
            raise BackendError(f"raw llama_decode failed after {self._held} tokens")
        self._held += len(tokens)

    def _argmax(self) -> int:
        row: Any = self._np.ctypeslib.as_array(self._llama_cpp.llama_get_logits_ith(self._ctx, -1),
                                               shape=(self._n_vocab,))
        return int(row.argmax())

    def close(self) -> None:
        self._llm.close()


class RawBatchLlama:
    """`n_seq` sequences in their own KV streams, driven as the kit's batch context drives them, with no kit
    code: a free slot takes the next job at once (the free slot whose kept stream shares most with it); the
    part of its prompt that differs from the held one is evaluated in a hold sequence and copied to the slot,
    or, where the slot's own stream shares more, evaluated in the slot; each step is one `llama_decode` of
    one completion token per running sequence in slot order, then an argmax of each row. `invariant` follows
    the kit's batch-invariant layout: every step's rows are a multiple of ROW_TILE (`step_window`, idle streams
    padded), all with logits, prefills are cut at multiples of PREFILL_CUT and reuse is `invariant_reuse`."""

    def __init__(self, path: Path, n_ctx_seq: int, n_seq: int, n_threads: int, invariant: bool = False) -> None:
        import llama_cpp
        import numpy as np

        from nlap_local.backends.batch_decode import PREFILL_CUT, step_rows

        self._llama_cpp, self._np = llama_cpp, np
        self._llm = llama_cpp.Llama(str(path), n_ctx=256, n_threads=n_threads, verbose=False)  # the weights
        self._streams = step_rows(n_seq) if invariant else n_seq
        self._invariant, self._cut = invariant, PREFILL_CUT if invariant else 512
        params = llama_cpp.llama_context_default_params()
        params.n_ctx, params.n_batch, params.n_ubatch = n_ctx_seq * (self._streams + 1), 512, 512
        params.n_seq_max, params.kv_unified = self._streams + 1, False
        params.n_threads = params.n_threads_batch = n_threads
        self._ctx = llama_cpp.llama_init_from_model(self._llm.model, params)
        self._memory = llama_cpp.llama_get_memory(self._ctx)
        self._batch = llama_cpp.llama_batch_init(512, 0, 1)
        self._n_vocab = int(self._llm.n_vocab())
        self.n_seq = n_seq
        self._held: list[int] = []
        self._kept: list[list[int]] = [[] for _ in range(self._streams)]
        self._prefilled = [0] * self._streams

    def replay(self, jobs: list[tuple[list[int], list[int]]]) -> float:
        """Seconds for every (prompt, completion tokens) job, `n_seq` at a time (the last completion token
        of each is produced, never fed back)."""
        from nlap_local.backends.batch_decode import PAD_TOKEN, invariant_reuse, step_window
        from nlap_local.backends.protocol import common_prefix_length

        llama_cpp, hold = self._llama_cpp, self._streams
        pending = list(enumerate(jobs))
        running: dict[int, list[int]] = {}  # slot -> [position, tokens fed, job index]
        start = time.perf_counter()
        while pending or running:
            free = [slot for slot in range(self.n_seq) if slot not in running]
            while free and pending:
                index, (prompt, _) = pending.pop(0)
                body = prompt[:-1]
                shared = {q: common_prefix_length(self._kept[q], body) for q in free}
                slot = max(free, key=shared.__getitem__)
                free.remove(slot)
                own, keep = shared[slot], common_prefix_length(self._held, body)
                if self._invariant:
                    own, keep = invariant_reuse(own, self._prefilled[slot], keep)
                if own > keep:
                    self._evaluate(body, own, slot)
                else:
                    self._evaluate(body, keep, hold)
                    self._held = list(body)
                    llama_cpp.llama_memory_seq_rm(self._memory, slot, -1, -1)
                    llama_cpp.llama_memory_seq_cp(self._memory, hold, slot, -1, -1)
                self._kept[slot], self._prefilled[slot] = list(body), len(body)
                running[slot] = [len(body), -1, index]
            items, rows, pads = [], {}, []
            for slot in step_window(list(running), self._streams, self._invariant):
                if slot not in running:
                    pads.append((slot, len(self._kept[slot])))
                    items.append((PAD_TOKEN, pads[-1][1], slot, True))
                    continue
                pos, fed, index = running[slot]
                prompt, completion = jobs[index]
                token = prompt[-1] if fed < 0 else completion[fed]
                rows[slot] = len(items)
                items.append((token, pos, slot, True))
                self._kept[slot].append(token)
            self._decode(items)
            for slot, end in pads:
                llama_cpp.llama_memory_seq_rm(self._memory, slot, end, -1)
            for slot in sorted(running):
                self._argmax(rows[slot])
                state = running[slot]
                state[0] += 1
                state[1] += 1
                if state[1] >= len(jobs[state[2]][1]) - 1:  # its last token is produced, not fed
                    del running[slot]  # the stream stays, as the kit's does
        return time.perf_counter() - start

    def _evaluate(self, tokens: list[int], start: int, seq: int) -> None:
        """Evaluate `tokens[start:]` into sequence `seq`, dropping what it held from `start` on."""
        from nlap_local.backends.batch_decode import prefill_cuts

        self._llama_cpp.llama_memory_seq_rm(self._memory, seq, start, -1)
        for first, stop in prefill_cuts(start, len(tokens), self._cut):
            self._decode([(t, first + i, seq, False) for i, t in enumerate(tokens[first:stop])])

    def _decode(self, items: list[tuple[int, int, int, bool]]) -> None:
        llama_cpp, batch = self._llama_cpp, self._batch
        batch.n_tokens = len(items)
        for i, (token, pos, seq, logits) in enumerate(items):
            batch.token[i], batch.pos[i], batch.n_seq_id[i] = token, pos, 1
            batch.seq_id[i][0], batch.logits[i] = seq, logits
        if llama_cpp.llama_decode(self._ctx, batch) != 0:
            raise BackendError(f"raw llama_decode of {len(items)} tokens failed")

    def _argmax(self, row: int) -> int:
        logits: Any = self._np.ctypeslib.as_array(self._llama_cpp.llama_get_logits_ith(self._ctx, row),
                                                  shape=(self._n_vocab,))
        return int(logits.argmax())

    def close(self) -> None:
        ctx, self._ctx = self._ctx, None
        if ctx:
            self._llama_cpp.llama_batch_free(self._batch)
            self._llama_cpp.llama_free(ctx)
        self._llm.close()
