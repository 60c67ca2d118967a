"""A deterministic backend for tests and baselines: fixed replies in order, or a function of the request."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.errors import BackendError
from nlap_local.backends.protocol import Completion, GenerationRequest

Reply = str | Callable[[GenerationRequest], str]


class ScriptedBackend:
    """Answers from a script. Token counts are whitespace-separated words (there is no tokenizer).

    Replies are validated against the request's constraint like any backend's, so a scripted planner
    test sees the same `parsed` / `validation_error` fields a model would produce. Nothing enforces the
    constraint; a callable is taken to be a function of the request, so it counts as deterministic.
    """

    name = "scripted"

    def __init__(self, replies: Sequence[str] | Callable[[GenerationRequest], str], model_id: str = "scripted",
                 cycle: bool = False, sequences: int = 1) -> None:
        if not 1 <= sequences <= 64:
            raise BackendError(f"sequences must be 1..64, not {sequences}.")
        self.model_id = model_id
        self.sequences = sequences
        self.model_sha256 = ""
        self._replies = replies
        self._cycle = cycle
        self._next = 0
        self.requests: list[GenerationRequest] = []  # what was asked, for assertions
        same_every_time = callable(replies) or (cycle and len(set(replies)) == 1)
        # a script answers a request with pictures as it answers any other (a scripted VLM, in tests)
        self.capabilities = Capabilities(constraint="none", deterministic=same_every_time,
                                         multi_sequence=sequences > 1, images=True)

    def generate(self, request: GenerationRequest) -> Completion:
        """The next scripted reply (or the callable's answer), validated."""
        self.requests.append(request)
        text = self._reply(request)
        cut = len(text.split()) > request.sampling.max_tokens
        if cut:
            text = " ".join(text.split()[: request.sampling.max_tokens])
        parsed, error = request.constraint.check(text) if request.constraint else (None, None)
        prompt_tokens = sum(len(m.text.split()) for m in request.messages)
        return Completion(
            text=text, finish_reason="length" if cut else "stop", prompt_tokens=prompt_tokens,
            completion_tokens=len(text.split()), prefill_seconds=0.0, decode_seconds=0.0,
            prompt_tokens_evaluated=prompt_tokens, backend=self.name, model=self.model_id, parsed=parsed,
            validation_error=str(error) if error else None, validation_kind=error.kind if error else None)

    def generate_stream(self, requests: Iterable[GenerationRequest]) -> Iterator[tuple[int, Completion | Exception]]:
        """Up to `sequences` requests at once, scheduled as a model decoding them together would: each
        takes one step per word of its reply, a free slot takes the next request at once, and completions
        come back in the order they finish (ties in slot order)."""
        source = enumerate(requests)
        running: list[list[Any]] = []  # [steps left, index, completion], in slot order
        while True:
            while len(running) < self.sequences and (item := next(source, None)) is not None:
                completion = self.generate(item[1])
                running.append([max(completion.completion_tokens, 1), item[0], completion])
            if not running:
                return
            for entry in running:
                entry[0] -= 1
            for entry in [e for e in running if e[0] == 0]:
                running.remove(entry)
                yield entry[1], entry[2]

    def _reply(self, request: GenerationRequest) -> str:
        if callable(self._replies):
            return self._replies(request)
        if self._next >= len(self._replies):
            if not self._cycle or not self._replies:
                raise BackendError(f"The scripted backend ran out of replies after {len(self._replies)}.")
            self._next = 0
        reply = self._replies[self._next]
        self._next += 1
        return reply

    def close(self) -> None:
        """Nothing to free."""
