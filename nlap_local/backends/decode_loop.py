"""The token loop shared by the local backends: stop on EOS, grammar completion, stop strings or length."""

from __future__ import annotations

import enum
from collections.abc import Callable

from nlap_local.backends.guidance import TokenMasker
from nlap_local.backends.protocol import Completion, GenerationRequest


class StepResult(enum.Enum):
    """What the loop does after a token."""

    CONTINUE = "continue"
    STOP = "stop"
    LENGTH = "length"


class TextCollector:
    """Collects sampled tokens, advances the grammar and decides when generation ends."""

    def __init__(self, detokenize: Callable[[list[int]], bytes], request: GenerationRequest,
                 masker: TokenMasker | None) -> None:
        self._detokenize = detokenize
        self._masker = masker
        self._max = request.sampling.max_tokens
        # A constraint decides its own end; stop strings could cut a JSON string in half.
        self._stops = request.sampling.stop if masker is None else ()
        self.tokens: list[int] = []
        self.sampled = 0  # tokens produced, sampled or forced (EOS included)
        self.forced = 0  # of those, how many the grammar forced (the backend counts them)
        self.finish = "length"
        self._cut: int | None = None

    def step(self, token: int, is_eog: bool) -> StepResult:
        """Take one sampled token."""
        self.sampled += 1
        if is_eog:
            self.finish = "stop"
            return StepResult.STOP
        self.tokens.append(token)
        if self._masker is not None:
            self._masker.consume(token)
            if self._masker.done:
                self.finish = "stop"
                return StepResult.STOP
        elif self._stops:
            text = self._text()
            hits = [i for i in (text.find(s) for s in self._stops) if i >= 0]
            if hits:
                self._cut = min(hits)
                self.finish = "stop"
                return StepResult.STOP
        if len(self.tokens) >= self._max:
            self.finish = "length"
            return StepResult.LENGTH
        return StepResult.CONTINUE

    def _text(self) -> str:
        return self._detokenize(self.tokens).decode("utf-8", errors="replace")

    def text(self) -> str:
        """The completion text (cut before a stop string)."""
        text = self._text()
        return text if self._cut is None else text[: self._cut]


def finish_completion(collector: TextCollector, request: GenerationRequest, backend: str, model: str,
                      prompt_tokens: int, reused: int, prefill_s: float, decode_s: float) -> Completion:
    """The completion, validated against the request's constraint."""
    text = collector.text()
    parsed, error = request.constraint.check(text) if request.constraint else (None, None)
    return Completion(
        text=text, finish_reason=collector.finish, prompt_tokens=prompt_tokens,
        completion_tokens=collector.sampled, prefill_seconds=prefill_s, decode_seconds=decode_s,
        forced_tokens=collector.forced, token_ids=tuple(collector.tokens),
        prompt_tokens_evaluated=prompt_tokens - reused, prompt_tokens_reused=reused,
        backend=backend, model=model, parsed=parsed,
        validation_error=str(error) if error else None, validation_kind=error.kind if error else None)
