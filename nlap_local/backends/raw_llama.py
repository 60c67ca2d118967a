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
