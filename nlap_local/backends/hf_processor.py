"""A transformers LogitsProcessor over an llguidance matcher (imported only by the transformers backend)."""

from __future__ import annotations

import torch
from transformers import LogitsProcessor

from nlap_local.backends.guidance import TokenMasker


class GuidanceLogitsProcessor(LogitsProcessor):
    """Masks tokens the grammar forbids; catches the matcher up with any sampled tokens it has not seen.

    Works inside `model.generate` (batch of one) and in the backend's own loop, which advances the
    matcher itself. The mask is applied with a plain `masked_fill_`: llguidance.torch's helper is wrapped
    in torch.compile, which dropped CPU decoding to 2.6 tok/s here.
    """

    def __init__(self, masker: TokenMasker, prompt_length: int) -> None:
        self.masker = masker
        self.prompt_length = prompt_length

    def __call__(self, input_ids: torch.LongTensor | None, scores: torch.FloatTensor) -> torch.FloatTensor:
        if input_ids is not None:  # None: the caller advances the matcher itself
            if input_ids.shape[0] != 1:
                raise ValueError("GuidanceLogitsProcessor handles a batch of one sequence")
            for token in input_ids[0, self.prompt_length + self.masker.consumed:].tolist():
                self.masker.consume(int(token))
        allowed = torch.from_numpy(self.masker.allowed().array())
        width = scores.shape[-1]
        forbid = torch.ones(width, dtype=torch.bool)
        forbid[: min(width, allowed.shape[0])] = ~allowed[:width]
        return scores.masked_fill(forbid, float("-inf"))  # type: ignore[return-value]
