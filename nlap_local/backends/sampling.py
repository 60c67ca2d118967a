"""Picking the next token from a logits row in numpy: greedy, or temperature / top-k / top-p with a seeded draw."""

from __future__ import annotations

from typing import Any

from nlap_local.backends.protocol import Sampling


class TokenPicker:
    """One per request: greedy at temperature 0, else a draw from a Generator seeded by `sampling.seed`."""

    def __init__(self, sampling: Sampling) -> None:
        import numpy as np

        self._np = np
        self._sampling = sampling
        self._rng = np.random.default_rng(sampling.seed) if sampling.temperature > 0 else None

    def pick(self, logits: Any, allowed: Any | None) -> int:
        """The next token. `logits` may be modified in place (it is the runtime's scratch row); `allowed`
        is what the grammar permits (a bool array, or a `guidance.AllowedTokens`), or None."""
        np = self._np
        if self._rng is None:
            best = int(logits.argmax())
            # the first best token overall, when allowed, is the first best of the allowed ones: no mask needed
            if allowed is None or _permits(allowed, best):
                return best
        if allowed is not None:
            mask = allowed.array() if hasattr(allowed, "permits") else allowed
            np.copyto(logits, -np.inf, where=~mask[: logits.shape[0]])
        if self._rng is None:
            return int(logits.argmax())
        s = self._sampling
        scores = logits.astype(np.float64) / s.temperature
        if 0 < s.top_k < scores.shape[0]:
            kth = np.partition(scores, -s.top_k)[-s.top_k]
            scores[scores < kth] = -np.inf
        probs = np.exp(scores - scores.max())
        probs /= probs.sum()
        if s.top_p < 1.0:
            order = np.argsort(-probs, kind="stable")
            ranked = probs[order]
            keep = np.cumsum(ranked) - ranked < s.top_p
            probs = np.zeros_like(probs)
            probs[order[keep]] = ranked[keep]
            probs /= probs.sum()
        index = int(np.searchsorted(np.cumsum(probs), self._rng.random(), side="right"))
        # rounding can leave the cumulative sum just under the draw: take the last token with any mass
        return index if index < probs.shape[0] and probs[index] > 0 else int(np.flatnonzero(probs)[-1])


def _permits(allowed: Any, token: int) -> bool:
    if hasattr(allowed, "permits"):
        return bool(allowed.permits(token))
    return token < allowed.shape[0] and bool(allowed[token])
