"""What one more row of a `llama_decode` costs: decode steps of K sequences and prefill chunks, raw llama.cpp."""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

# The median episode of the two comparison sweeps (records of 2026-12-24, seeds 0-4 of the paper's 15 tasks on
# the kit): Qwen2.5-Coder-0.5B cap-cot held 2193 prompt tokens, of which 1798 came from the kit's prefix reuse,
# and wrote 338; the 1.5B cot+anchored 1668, 1280 and 301. The defaults are the 0.5B's.
CONTEXT = 2193
PREFILLED = 2193 - 1798
COMPLETION = 338
N_BATCH = 512


@dataclass
class Costs:
    """Milliseconds, medians over repetitions, for one model on this machine."""

    model: str
    threads: int
    context: int
    prefilled: int  # an episode's own prompt tokens (past the reused prefix), for the ceiling
    completion: int  # an episode's completion tokens, for the ceiling
    decode_step_ms: dict[int, float] = field(default_factory=dict)  # K sequences, one token each, at `context`
    prefill_chunk_ms: dict[int, float] = field(default_factory=dict)  # C prompt tokens of one sequence
    mixed_ms: dict[str, float] = field(default_factory=dict)  # "K+C": K decode rows and a C-token chunk together

    def per_decoded_token(self) -> dict[int, float]:
        return {k: t / k for k, t in self.decode_step_ms.items()}

    def per_prefilled_token(self) -> dict[int, float]:
        return {c: t / c for c, t in self.prefill_chunk_ms.items()}

    def episodes_per_hour(self, k: int) -> float:
        """The ceiling at K in flight: every step full, each episode's own prompt part prefilled at the
        best chunk's rate, nothing else in the loop (no grammar, no simulator, no idle slot)."""
        best_prefill = min(self.per_prefilled_token().values())
        seconds = (self.completion * self.per_decoded_token()[k] + self.prefilled * best_prefill) / 1000
        return 3600 / seconds

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["decode_ms_per_token"] = {k: round(v, 2) for k, v in self.per_decoded_token().items()}
        out["prefill_ms_per_token"] = {c: round(v, 2) for c, v in self.per_prefilled_token().items()}
        out["episodes_per_hour_ceiling"] = {k: round(self.episodes_per_hour(k), 1) for k in self.decode_step_ms}
        return out


class Rows:
    """A llama.cpp context of `n_seq` KV streams of `n_ctx_seq` cells each, fed hand-built batches."""

    def __init__(self, path: str, n_ctx_seq: int, n_seq: int, threads: int) -> None:
        import llama_cpp

        self.llama_cpp = llama_cpp
        self.llm = llama_cpp.Llama(path, n_ctx=256, n_threads=threads, verbose=False)  # the weights only
        params = llama_cpp.llama_context_default_params()
        params.n_ctx, params.n_batch, params.n_ubatch = n_ctx_seq * n_seq, N_BATCH, N_BATCH
        params.n_seq_max, params.kv_unified = n_seq, False
        params.n_threads = params.n_threads_batch = threads
        self.ctx = llama_cpp.llama_init_from_model(self.llm.model, params)
        if not self.ctx:
            raise RuntimeError(f"llama.cpp could not make a context of {n_seq} x {n_ctx_seq} cells")
        self.memory = llama_cpp.llama_get_memory(self.ctx)
        self.batch = llama_cpp.llama_batch_init(N_BATCH, 0, 1)
        self.n_vocab = int(self.llm.n_vocab())

    def decode(self, items: Sequence[tuple[int, int, int, bool]]) -> float:
        """Seconds of one `llama_decode` of (token, position, sequence, wants logits) rows."""
        batch = self.batch
        batch.n_tokens = len(items)
        for i, (token, pos, seq, logits) in enumerate(items):
            batch.token[i], batch.pos[i], batch.n_seq_id[i] = token, pos, 1
            batch.seq_id[i][0], batch.logits[i] = seq, logits
        started = time.perf_counter()
        if self.llama_cpp.llama_decode(self.ctx, batch) != 0:
            raise RuntimeError(f"llama_decode of {len(items)} rows failed")
        return time.perf_counter() - started

    def fill(self, seq: int, tokens: Sequence[int]) -> None:
        for at in range(0, len(tokens), N_BATCH):
            chunk = tokens[at:at + N_BATCH]
            self.decode([(t, at + i, seq, False) for i, t in enumerate(chunk)])

    def copy(self, source: int, target: int) -> None:
        self.llama_cpp.llama_memory_seq_rm(self.memory, target, -1, -1)
        self.llama_cpp.llama_memory_seq_cp(self.memory, source, target, -1, -1)

    def trim(self, seq: int, keep: int) -> None:
        self.llama_cpp.llama_memory_seq_rm(self.memory, seq, keep, -1)

    def close(self) -> None:
        self.llama_cpp.llama_batch_free(self.batch)
        self.llama_cpp.llama_free(self.ctx)
        self.llm.close()


def measure(path: str, model: str, ks: Sequence[int], chunks: Sequence[int], *, context: int = CONTEXT,
            prefilled: int = PREFILLED, completion: int = COMPLETION, steps: int = 8, repeats: int = 3,
            threads: int = 2, progress: bool = False) -> Costs:
    """Decode steps of K sequences each holding `context` tokens (one prefilled, copied to the rest) and prefill
    chunks appended to a `context`-token sequence; then K decode rows and a chunk in one call."""
    import numpy as np

    n_seq = max(ks) + 1  # the last stream takes the prefill chunks
    rows = Rows(path, context + max(steps * repeats, max(chunks)) + 8, n_seq, threads)
    rng = np.random.default_rng(0)
    tokens = [int(t) for t in rng.integers(1000, rows.n_vocab - 1000, context + 1024)]
    costs = Costs(model, threads, context, prefilled, completion)
    try:
        rows.fill(0, tokens[:context])
        for seq in range(1, n_seq):
            rows.copy(0, seq)
        prefill_seq = n_seq - 1
        for k in ks:
            times = []
            for r in range(repeats):
                for s in range(k):
                    rows.trim(s, context)
                for step in range(steps):
                    pos = context + step
                    times.append(rows.decode([(tokens[pos], pos, s, True) for s in range(k)]))
                del r
            costs.decode_step_ms[k] = 1000 * statistics.median(times)
            if progress:
                print(f"{model}: K = {k}: {costs.decode_step_ms[k]:.1f} ms a step", file=sys.stderr, flush=True)
        for c in chunks:
            times = []
            for _ in range(repeats):
                rows.trim(prefill_seq, context)
                times.append(rows.decode([(tokens[context + i], context + i, prefill_seq, i == c - 1)
                                          for i in range(c)]))
            costs.prefill_chunk_ms[c] = 1000 * statistics.median(times)
            if progress:
                print(f"{model}: chunk {c}: {costs.prefill_chunk_ms[c]:.1f} ms", file=sys.stderr, flush=True)
        k = 8 if 8 in ks else ks[0]
        for c in (cc for cc in chunks if cc <= N_BATCH - k):
            times = []
            for _ in range(repeats):
                for s in range(k):
                    rows.trim(s, context)
                rows.trim(prefill_seq, context)
                items = [(tokens[context], context, s, True) for s in range(k)]
                items += [(tokens[context + i], context + i, prefill_seq, i == c - 1) for i in range(c)]
                times.append(rows.decode(items))
            costs.mixed_ms[f"{k}+{c}"] = 1000 * statistics.median(times)
    finally:
        rows.close()
    return costs


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m nlap_local.benchmarks.batch_cost", description=(
        "Raw llama.cpp, no kit code: the time of one decode step of K sequences (one token each, every row's "
        "logits read) at an episode's context, of prefill chunks, and of both in one llama_decode."))
    parser.add_argument("--model", required=True, help="a catalog id or a .gguf path")
    parser.add_argument("--ks", default="1,2,4,8,16,32")
    parser.add_argument("--chunks", default="1,8,32,64,128,256,512")
    parser.add_argument("--context", type=int, default=CONTEXT, help="tokens each sequence holds")
    parser.add_argument("--prefilled", type=int, default=PREFILLED, help="an episode's own prompt tokens")
    parser.add_argument("--completion", type=int, default=COMPLETION, help="an episode's completion tokens")
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    from nlap_local.backends.fetch import require_cached
    from nlap_local.backends.modelref import resolve_model

    entry = resolve_model(args.model)
    path = require_cached(entry)
    costs = measure(str(path), entry.ref, [int(k) for k in args.ks.split(",")],
                    [int(c) for c in args.chunks.split(",")], context=args.context, prefilled=args.prefilled,
                    completion=args.completion, steps=args.steps,
                    repeats=args.repeats, threads=args.threads, progress=True)
    json.dump(costs.to_dict(), sys.stdout)
    print()


if __name__ == "__main__":
    main()
