"""Draft tokens looked up in a sequence's own prompt and output (prompt-lookup speculation)."""

from __future__ import annotations

from collections.abc import Iterable

# The n-gram lengths tried, longest first: a longer match predicts its continuation better, and a single token
# matches almost anywhere (llama.cpp's lookup decoding and vLLM's n-gram speculation use 1-4 and 1-3).
NGRAMS = (3, 2)


class NgramDrafter:
    """Proposes the tokens that followed the last time the history's final n tokens occurred in it.

    NLaP's reasoning and plans copy the scene description (ids, names, textures, coordinates), so a run of
    the output often repeats a run of the prompt. An index maps each n-gram to where its latest occurrence
    was followed, so extending the history and drafting cost O(1) per token, not a scan of the history."""

    def __init__(self, history: Iterable[int] = ()) -> None:
        self.tokens: list[int] = []
        self._follows: dict[int, dict[tuple[int, ...], int]] = {n: {} for n in NGRAMS}
        self.extend(history)

    def extend(self, tokens: Iterable[int]) -> None:
        for token in tokens:
            at = len(self.tokens)
            for n, follows in self._follows.items():
                if at >= n:  # the n-gram that ends just before `token` is followed by it
                    follows[tuple(self.tokens[at - n:at])] = at
            self.tokens.append(token)

    def draft(self, most: int) -> list[int]:
        """Up to `most` tokens that continue the history, from its longest n-gram seen before (else none)."""
        if most < 1:
            return []
        for n, follows in self._follows.items():
            if len(self.tokens) < n:
                continue
            start = follows.get(tuple(self.tokens[-n:]))
            if start is not None:
                return self.tokens[start:start + most]
        return []


def speculation_width(useful: list[int], most: int) -> int:
    """The rows every sequence gets in a speculative step (llama.cpp decodes the step as one ubatch only when
    each sequence has as many rows as the others): the largest width that at least half of the sequences fill
    with tokens they have (pending and drafted); the others are padded with guesses that are likely rejected,
    so a wider step pays for rows that mostly decode nothing."""
    if not useful:
        return 1
    half = -(-len(useful) // 2)
    ranked = sorted((min(u, most) for u in useful), reverse=True)
    return max(1, ranked[half - 1])
