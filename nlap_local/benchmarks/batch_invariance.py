"""What llama.cpp's CPU path changes with the batch: a sequence's logits against the rows beside it and the prefill's split.

Run as `python -m nlap_local.benchmarks.batch_invariance [--model ID] [--json]`. One llama.cpp context of
separate KV streams (as the kit's batched decoding uses) decodes a ~600-token prompt greedily:

* beside R - 1 other sequences in every step, for several R (how many rows each `llama_decode` has), and
  beside two different sets of neighbours at the same R;
* after its prompt was prefilled in one piece, or split into pieces of several sizes, or continued from a
  prefix copied from another stream (the kit's held prefix).

Each variant's logits are compared bit for bit with the others and grouped into classes: variants in one
class give the same text by construction; a different class may round differently and change a near-tie.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from typing import Any

STREAMS = 33  # the prompt's stream and up to 32 neighbours
STREAM_CELLS = 1024
STEPS = 8
ROWS = (1, 2, 3, 4, 8, 16, 32)


class Probe:
    """A llama.cpp context of STREAMS separate streams and the helpers to decode into it."""

    def __init__(self, model_id: str) -> None:
        import llama_cpp
        import numpy as np

        from nlap_local.backends.catalog import get_entry
        from nlap_local.backends.fetch import require_cached

        self.lc, self.np = llama_cpp, np
        self.llm = llama_cpp.Llama(str(require_cached(get_entry(model_id))), n_ctx=256, n_threads=2, verbose=False)
        self.n_vocab = int(self.llm.n_vocab())
        params = llama_cpp.llama_context_default_params()
        params.n_ctx, params.n_batch, params.n_ubatch = STREAM_CELLS * STREAMS, 2048, 512
        params.n_seq_max, params.kv_unified = STREAMS, False
        params.n_threads = params.n_threads_batch = 2
        self.ctx = llama_cpp.llama_init_from_model(self.llm.model, params)
        self.memory = llama_cpp.llama_get_memory(self.ctx)
        self.batch = llama_cpp.llama_batch_init(2048, 0, 1)

    def tokens(self, text: str) -> list[int]:
        return list(self.llm.tokenize(text.encode(), add_bos=True, special=False))

    def decode(self, items: list[tuple[int, int, int, bool]]) -> None:
        """(token, position, stream, wants logits) items in one llama_decode."""
        self.batch.n_tokens = len(items)
        for i, (token, pos, seq, want) in enumerate(items):
            self.batch.token[i], self.batch.pos[i], self.batch.n_seq_id[i] = token, pos, 1
            self.batch.seq_id[i][0], self.batch.logits[i] = seq, want
        if self.lc.llama_decode(self.ctx, self.batch) != 0:
            raise RuntimeError(f"llama_decode failed on {len(items)} rows")

    def logits(self, row: int) -> Any:
        pointer = self.lc.llama_get_logits_ith(self.ctx, row)
        return self.np.ctypeslib.as_array(pointer, shape=(self.n_vocab,)).copy()

    def prefill(self, prompt: list[int], seq: int, pieces: tuple[int, ...] = (), start: int = 0) -> Any:
        """`prompt[start:]` into stream `seq`, in pieces ending at `pieces` (then the end); the last logits."""
        edges = [start, *pieces, len(prompt)]
        for a, b in itertools.pairwise(edges):
            self.decode([(t, i, seq, i == b - 1) for i, t in enumerate(prompt[a:b], start=a)])
        return self.logits(len(prompt) - 1 - edges[-2])

    def greedy(self, prompt: list[int], neighbours: list[list[int]], pieces: tuple[int, ...] = (),
               copied: int = 0) -> Any:
        """The prompt's logits over its last prefill position and STEPS greedy steps, each step one decode
        with every neighbour's next token beside it (neighbours prefilled alone, in streams 1..n)."""
        np = self.np
        self.lc.llama_memory_clear(self.memory, True)
        if copied:  # a prefix evaluated in another stream and copied in, as the kit's held prefix
            self.prefill(prompt[:copied], STREAMS - 1)
            self.lc.llama_memory_seq_cp(self.memory, STREAMS - 1, 0, -1, -1)
            self.lc.llama_memory_seq_rm(self.memory, STREAMS - 1, -1, -1)
        first = self.prefill(prompt, 0, pieces, start=copied)
        state = [(int(np.argmax(first)), len(prompt))]
        for seq, other in enumerate(neighbours, start=1):
            state.append((int(np.argmax(self.prefill(other, seq))), len(other)))
        rows = [first]
        for _ in range(STEPS):
            self.decode([(token, pos, seq, True) for seq, (token, pos) in enumerate(state)])
            rows.append(self.logits(0))
            state = [(int(np.argmax(self.logits(seq))), pos + 1) for seq, (_, pos) in enumerate(state)]
        return np.stack(rows)


def classes(variants: dict[str, Any]) -> dict[str, int]:
    """Each variant's class: variants whose logits are equal bit for bit share one (numbered by first seen)."""
    import numpy as np

    seen: list[Any] = []
    out = {}
    for name, rows in variants.items():
        out[name] = next((k for k, rep in enumerate(seen) if np.array_equal(rep, rows)), len(seen))
        if out[name] == len(seen):
            seen.append(rows)
    return out


def measure(model_id: str) -> dict[str, Any]:
    from nlap_local.core.paths import data_dir

    probe = Probe(model_id)
    prompt = probe.tokens((data_dir("prompts") / "system.j2").read_text()[:2400])
    some = [probe.tokens(f"Neighbour {i}: the quick brown fox jumps over the lazy dog. " * (1 + i % 5))
            for i in range(STREAMS - 2)]
    other = [probe.tokens(f"Another text {i} about rivers, kitchens and the spring weather. " * (2 + i % 3))
             for i in range(STREAMS - 2)]
    n = len(prompt)
    rows = {f"{r} row(s) per step": probe.greedy(prompt, some[:r - 1]) for r in ROWS}
    rows["8 rows, other neighbours"] = probe.greedy(prompt, other[:7])
    prefill = {"one piece": rows["1 row(s) per step"], "pieces 200 + rest": probe.greedy(prompt, [], (200,)),
               "pieces 100 + 200 + rest": probe.greedy(prompt, [], (100, 300)),
               "last 64 alone": probe.greedy(prompt, [], (n - 64,)), "last 8 alone": probe.greedy(prompt, [], (n - 8,)),
               "last 2 alone": probe.greedy(prompt, [], (n - 2,)), "last 1 alone": probe.greedy(prompt, [], (n - 1,)),
               "prefix of 200 copied": probe.greedy(prompt, [], copied=200),
               "prefix of n - 2 copied": probe.greedy(prompt, [], copied=n - 2)}
    return {"model": model_id, "prompt_tokens": n, "steps": STEPS,
            "decode_rows": classes(rows), "prefill_split": classes(prefill)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="smollm2-135m-instruct-q4_1")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    args = parser.parse_args(argv)
    result = measure(args.model)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{result['model']}: a {result['prompt_tokens']}-token prompt, {STEPS} greedy steps; variants with the "
          "same class give bit-identical logits")
    for group in ("decode_rows", "prefill_split"):
        for name, k in result[group].items():
            print(f"  {group:13s} {name:28s} class {k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
