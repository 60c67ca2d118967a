"""The backend protocol: a request (messages, constraint, decoding) in, a completion (text, counts, timings) out."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, runtime_checkable

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.constraint import OutputConstraint, ParsedOutput
from nlap_local.backends.options import LocalOptions

ROLES = ("system", "user", "assistant")


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class TextPart:
    """Text inside a message whose content mixes text and pictures."""

    text: str


@dataclass(frozen=True)
class ImagePart:
    """A picture inside a message, as PNG bytes. Only a backend whose `capabilities.images` is set takes one."""

    png: bytes = field(repr=False)

    def __post_init__(self) -> None:
        if not self.png.startswith(PNG_SIGNATURE):
            raise ValueError("an image part must hold PNG bytes (they start with the PNG signature)")

    @property
    def sha256(self) -> str:
        import hashlib

        return hashlib.sha256(self.png).hexdigest()

    @property
    def data_url(self) -> str:
        """The picture as an OpenAI-style `image_url` (base64 PNG)."""
        import base64

        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


ContentPart = TextPart | ImagePart


@dataclass(frozen=True)
class Message:
    """One chat message: text, or a tuple of text and image parts in reading order."""

    role: str
    content: str | tuple[ContentPart, ...]

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"message role must be one of {ROLES}, not {self.role!r}")
        if not isinstance(self.content, str):
            if isinstance(self.content, list):
                object.__setattr__(self, "content", tuple(self.content))
            if not isinstance(self.content, tuple) or not all(isinstance(p, TextPart | ImagePart) for p in self.content):
                raise ValueError("message content must be a string or a tuple of TextPart and ImagePart")

    @property
    def text(self) -> str:
        """The message's text (its text parts joined)."""
        if isinstance(self.content, str):
            return self.content
        return "".join(p.text for p in self.content if isinstance(p, TextPart))

    @property
    def images(self) -> tuple[ImagePart, ...]:
        """The message's pictures, in order (none for a text message)."""
        return () if isinstance(self.content, str) else tuple(p for p in self.content if isinstance(p, ImagePart))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form; pictures by sha256 (what the replay key needs), not by their bytes."""
        if isinstance(self.content, str):
            return {"role": self.role, "content": self.content}
        parts = [{"type": "text", "text": p.text} if isinstance(p, TextPart) else
                 {"type": "image", "media_type": "image/png", "sha256": p.sha256} for p in self.content]
        return {"role": self.role, "content": parts}


@dataclass(frozen=True)
class Sampling:
    """Decoding settings. Greedy (temperature 0) by default: the same request gives the same text."""

    temperature: float = 0.0
    top_p: float = 1.0
    top_k: int = 0
    max_tokens: int = 512  # always explicit: llama-cpp-python's own default is 16
    seed: int = 0
    stop: tuple[str, ...] = ()  # applies to unconstrained requests; a constraint decides its own end

    def __post_init__(self) -> None:
        if self.max_tokens <= 0:
            raise ValueError("max_tokens must be positive")
        if self.temperature < 0:
            raise ValueError("temperature must be >= 0")


@dataclass(frozen=True)
class GenerationRequest:
    """What a backend is asked: chat messages, an optional output constraint, decoding settings."""

    messages: tuple[Message, ...]
    constraint: OutputConstraint | None = None
    sampling: Sampling = field(default_factory=Sampling)

    @classmethod
    def chat(cls, prompt: str, system: str | None = None, constraint: OutputConstraint | None = None,
             sampling: Sampling | None = None) -> GenerationRequest:
        """A one-turn request, with an optional system prompt."""
        messages = ((Message("system", system),) if system else ()) + (Message("user", prompt),)
        return cls(messages, constraint, sampling or Sampling())

    def to_dict(self) -> dict[str, Any]:
        """A plain, JSON-ready form (the replay cache's key is built from it)."""
        return {
            "messages": [m.to_dict() for m in self.messages],
            "constraint": self.constraint.to_dict() if self.constraint else None,
            "sampling": {**asdict(self.sampling), "stop": list(self.sampling.stop)},
        }

    def canonical_json(self) -> str:
        """Stable text of the whole request."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), ensure_ascii=False)


@dataclass(frozen=True)
class Completion:
    """What came back, with token counts and timings.

    `prompt_tokens_reused` counts prompt tokens whose KV state was kept from the previous request (prefix
    reuse); `prompt_tokens_evaluated` the ones computed now. Under a constraint, `parsed` holds the
    validated output, or `validation_error` says why the text fails (for example, cut off by max_tokens).
    """

    text: str
    finish_reason: str  # "stop" (EOS, stop string or grammar complete) | "length"
    prompt_tokens: int
    completion_tokens: int
    prefill_seconds: float
    decode_seconds: float
    prompt_tokens_evaluated: int = 0
    prompt_tokens_reused: int = 0
    backend: str = ""
    model: str = ""
    parsed: ParsedOutput | None = None
    validation_error: str | None = None
    validation_kind: str | None = None
    replayed: bool = False
    forced_tokens: int = 0  # completion tokens the grammar forced (decoded as a batch, not sampled)
    token_ids: tuple[int, ...] = ()  # the completion's tokens (local backends), EOS excluded

    @property
    def decode_tokens_per_second(self) -> float:
        """Decode speed; the first token is counted with the prefill."""
        return (self.completion_tokens - 1) / self.decode_seconds if self.decode_seconds > 0 else 0.0

    @property
    def prefill_tokens_per_second(self) -> float:
        """Prefill speed over the tokens actually evaluated."""
        return self.prompt_tokens_evaluated / self.prefill_seconds if self.prefill_seconds > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form (the replay cache stores it)."""
        data = asdict(self)
        data["parsed"] = asdict(self.parsed) if self.parsed else None
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Completion:
        """The inverse of `to_dict`."""
        parsed = data.get("parsed")
        return cls(**{**data, "parsed": ParsedOutput(**parsed) if parsed else None,
                      "token_ids": tuple(data.get("token_ids", ()))})


@runtime_checkable
class Backend(Protocol):
    """Anything that turns a request into a completion. Backends know nothing of scenes or tasks.

    `check_backend(backend)` (backends/check.py) runs the conformance checks on an implementation.
    """

    name: str  # one of ids.BACKEND_IDS for the kit's own backends
    model_id: str
    model_sha256: str  # of the weights file; "" when unknown (a remote server)

    @property
    def capabilities(self) -> Capabilities:
        """What this backend can do (a class attribute where it is fixed, a property where config decides)."""
        ...

    def generate(self, request: GenerationRequest) -> Completion: ...

    def close(self) -> None:
        """Free what the backend holds; calling it again does nothing."""
        ...


@runtime_checkable
class LocalBackend(Backend, Protocol):
    """A backend that runs a model in this process: its tokenizer, KV state and threads are reachable."""

    fast_forward: bool  # decode tokens the grammar forces as one batch; True only where capabilities allow

    @property
    def threads(self) -> int:
        """Threads the model runs with."""
        ...

    def tokenize_prompt(self, request: GenerationRequest) -> list[int]:
        """The prompt tokens `generate` would evaluate for `request`."""
        ...

    def reset(self) -> None:
        """Forget the KV state: the next prompt is evaluated in full."""
        ...


@runtime_checkable
class BatchBackend(Backend, Protocol):
    """A backend that serves several requests at once (`capabilities.multi_sequence`): one model decoding
    several sequences together (llama.cpp), or concurrent requests to a server that batches them."""

    @property
    def sequences(self) -> int:
        """How many requests it serves at once (1: one after another)."""
        ...

    def generate_stream(self, requests: Iterable[GenerationRequest]) -> Iterator[tuple[int, Completion | Exception]]:
        """(index in `requests`, completion) for each request, in the order they finish, up to `sequences`
        at a time. A request is drawn only when it can start, so callers may build each one just in time.
        A request that fails on its own (an HTTP server's answer) gets its non-fatal error in its place;
        any other error ends the stream."""
        ...


def stream_completions(backend: Backend, requests: Iterable[GenerationRequest]
                       ) -> Iterator[tuple[int, Completion | Exception]]:
    """`generate_stream` where the backend serves several requests at once, else `generate` one after
    another (in order), with the same contract."""
    if isinstance(backend, BatchBackend) and backend.capabilities.multi_sequence and backend.sequences > 1:
        yield from backend.generate_stream(requests)
        return
    from nlap_local.backends.errors import HttpBackendError

    for index, request in enumerate(requests):
        try:
            completion: Completion | Exception = backend.generate(request)
        except HttpBackendError as exc:
            if exc.fatal:
                raise
            completion = exc
        yield index, completion


class LocalBackendClass(Protocol):
    """A local backend class: built from a catalog entry whose verified file is in the cache."""

    def from_entry(self, entry: ModelEntry, options: LocalOptions | None = None) -> LocalBackend:
        """Load `entry`'s model (a classmethod on the class)."""
        ...


def prefix_order(requests: Sequence[GenerationRequest]) -> list[int]:
    """Indices of `requests` ordered so that those sharing leading messages run back to back.

    llama.cpp keeps the KV state of the longest common token prefix with the previous call, so episodes
    with the same system prompt and example should be adjacent. The sort is stable: ties keep input order.
    """
    def key(index: int) -> tuple[str, ...]:
        return tuple(f"{m.role}\x00{m.content if isinstance(m.content, str) else json.dumps(m.to_dict())}"
                     for m in requests[index].messages[:-1])

    return sorted(range(len(requests)), key=key)


def common_prefix_length(a: Sequence[int], b: Sequence[int]) -> int:
    """Length of the common leading run of two token sequences."""
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return n
