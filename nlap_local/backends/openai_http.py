"""The OpenAI-compatible HTTP backend: any /v1/chat/completions server, with retries and a constraint dialect."""

from __future__ import annotations

import http.client
import json
import math
import os
import time
import urllib.error
import urllib.request
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.errors import BackendError, HttpBackendError
from nlap_local.backends.http_deadline import MAX_BODY, Deadline, read_capped, retry_after
from nlap_local.backends.http_dialects import LLAMA_FAMILY, check_dialect, constraint_fields, constraint_mode
from nlap_local.backends.protocol import Completion, GenerationRequest, Message, TextPart

ENV_PREFIX = "NLAP_OPENAI_"
RETRIED = ("connection", "server_error", "rate_limited")  # a timeout is not: the next try would likely time out too


@dataclass(frozen=True)
class HttpConfig:
    """Where the server is and how to talk to it. The API key is never printed (repr=False)."""

    base_url: str  # e.g. "http://127.0.0.1:8000/v1"
    model: str
    api_key: str | None = field(default=None, repr=False)
    dialect: str = "json_schema"
    timeout_s: float = 120.0  # the whole of one attempt: connect, wait for the answer and read it
    max_retries: int = 3  # extra attempts after the first, on connection errors, 5xx and 429
    backoff_s: float = 0.5  # doubled after each failed attempt

    def __post_init__(self) -> None:
        check_dialect(self.dialect)
        if not self.base_url.startswith(("http://", "https://")):
            raise BackendError(f"The server URL {self.base_url!r} must start with http:// or https://.")

    @classmethod
    def from_env(cls, model: str | None = None, **overrides: Any) -> HttpConfig:
        """From NLAP_OPENAI_BASE_URL, _MODEL, _API_KEY (or OPENAI_API_KEY), _DIALECT, _TIMEOUT; `overrides` win."""
        env = os.environ
        values: dict[str, Any] = {
            "base_url": env.get(f"{ENV_PREFIX}BASE_URL"),
            "model": model or env.get(f"{ENV_PREFIX}MODEL"),
            "api_key": env.get(f"{ENV_PREFIX}API_KEY") or env.get("OPENAI_API_KEY"),
            "dialect": env.get(f"{ENV_PREFIX}DIALECT", "json_schema"),
            "timeout_s": _seconds(env.get(f"{ENV_PREFIX}TIMEOUT", "120"), f"{ENV_PREFIX}TIMEOUT"),
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        if not values["base_url"] or not values["model"]:
            raise BackendError("The HTTP backend needs a server URL and a model name.",
                               hint=f"Set {ENV_PREFIX}BASE_URL (like http://127.0.0.1:8000/v1) and "
                                    f"{ENV_PREFIX}MODEL, or pass them explicitly.")
        return cls(**values)


def message_content(message: Message) -> str | list[dict[str, Any]]:
    """A message's `content` as OpenAI's chat API takes it: a string, or text and `image_url` parts (base64 PNG
    data URLs, which llama.cpp's server with a projector, vLLM, Ollama and LM Studio all read)."""
    if isinstance(message.content, str):
        return message.content
    return [{"type": "text", "text": part.text} if isinstance(part, TextPart) else
            {"type": "image_url", "image_url": {"url": part.data_url}} for part in message.content]


class OpenAIHttpBackend:
    """Chat completions over HTTP. Knows nothing of the server's weights, so `model_sha256` is caller-supplied."""

    name = "openai_http"

    def __init__(self, config: HttpConfig, model_id: str | None = None, model_sha256: str = "",
                 sequences: int = 1) -> None:
        if not 1 <= sequences <= 64:
            raise BackendError(f"sequences must be 1..64, not {sequences}.")
        self.config = config
        self.model_id = model_id or config.model
        self.model_sha256 = model_sha256
        self.sequences = sequences  # requests in flight at once (`generate_stream`)

    @property
    def capabilities(self) -> Capabilities:
        """The configured dialect's constraint mode. Prefix reuse, determinism and seeds are the server's
        business (the counts are what it reports), so none of them is promised here."""
        dialect = self.config.dialect
        return Capabilities(constraint=constraint_mode(dialect), free_reasoning=dialect == "gbnf",
                            multi_sequence=True, images=True)

    def body(self, request: GenerationRequest) -> dict[str, Any]:
        """The JSON body sent for `request` (the constraint in this server's dialect)."""
        s = request.sampling
        body: dict[str, Any] = {
            "model": self.config.model,
            "messages": [{"role": m.role, "content": message_content(m)} for m in request.messages],
            "temperature": s.temperature, "top_p": s.top_p, "max_tokens": s.max_tokens, "seed": s.seed,
        }
        if s.stop and request.constraint is None:
            body["stop"] = list(s.stop)
        if self.config.dialect in LLAMA_FAMILY:
            body.update({"repeat_penalty": 1.0, "top_k": s.top_k, "min_p": 0.0})
        body.update(constraint_fields(self.config.dialect, request.constraint))
        return body

    def generate(self, request: GenerationRequest) -> Completion:
        """POST the request (retrying transient failures), then validate the reply against the constraint."""
        payload = json.dumps(self.body(request)).encode("utf-8")
        start = time.perf_counter()
        reply = self._post_with_retries("/chat/completions", payload)
        wall = time.perf_counter() - start
        return self._completion(reply, request, wall)

    def generate_stream(self, requests: Iterable[GenerationRequest]) -> Iterator[tuple[int, Completion | Exception]]:
        """Up to `sequences` requests in flight at once, each on its own thread and connection (a server
        with several slots, llama.cpp's `--parallel` or vLLM, batches them); completions in the order they
        finish. A request's non-fatal HTTP error takes its place; a fatal one ends the stream."""
        from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

        source = enumerate(requests)  # drawn on this thread only: callers build requests just in time
        pool = ThreadPoolExecutor(self.sequences, thread_name_prefix="nlap-http")
        running: dict[Future[Completion], int] = {}
        try:
            while True:
                while len(running) < self.sequences and (item := next(source, None)) is not None:
                    running[pool.submit(self.generate, item[1])] = item[0]
                if not running:
                    return
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=running.__getitem__):  # the same order when several finish
                    index = running.pop(future)
                    try:
                        completion: Completion | Exception = future.result()
                    except HttpBackendError as exc:
                        if exc.fatal:
                            raise
                        completion = exc
                    yield index, completion
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    def _post_with_retries(self, path: str, payload: bytes) -> dict[str, Any]:
        attempts = 1 + max(0, self.config.max_retries)
        last: HttpBackendError | None = None
        for attempt in range(1, attempts + 1):
            try:
                return self._post(path, payload, attempt)
            except HttpBackendError as exc:
                if exc.kind not in RETRIED:
                    raise
                last = exc
                if attempt < attempts:
                    time.sleep(exc.retry_after if exc.retry_after is not None
                               else self.config.backoff_s * 2 ** (attempt - 1))
        assert last is not None
        raise HttpBackendError(last.kind, f"{last.message} (gave up after {attempts} attempts)",
                               status=last.status, attempts=attempts)

    def _post(self, path: str, payload: bytes, attempt: int) -> dict[str, Any]:
        url = self.config.base_url.rstrip("/") + path
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.config.api_key:
            headers["Authorization"] = f"Bearer {self.config.api_key}"
        http_request = urllib.request.Request(url, data=payload, headers=headers, method="POST")
        deadline = Deadline(self.config.timeout_s)
        late = HttpBackendError("timeout", f"The server at {url} did not send a complete answer within "
                                f"{self.config.timeout_s:g} s.", attempts=attempt)
        with deadline:  # everything below, error bodies included, is read before the deadline
            try:
                with deadline.opener().open(http_request, timeout=self.config.timeout_s) as response:
                    raw = read_capped(response, MAX_BODY)
            except urllib.error.HTTPError as exc:
                error = self._status_error(url, exc, attempt)
                raise (late if deadline.expired else error) from exc
            except TimeoutError as exc:
                raise late from exc
            except urllib.error.URLError as exc:
                if deadline.expired or isinstance(exc.reason, TimeoutError):
                    raise late from exc
                raise HttpBackendError("connection", f"Could not reach {url}: {self._redact(str(exc.reason))}.",
                                       attempts=attempt) from exc
            except (OSError, http.client.HTTPException) as exc:
                if deadline.expired:
                    raise late from exc
                raise HttpBackendError("connection", f"The connection to {url} failed: "
                                       f"{self._redact(repr(exc))}.", attempts=attempt) from exc
        if deadline.expired:
            raise late
        if raw is None:
            raise HttpBackendError("bad_response", f"The server at {url} sent more than {MAX_BODY >> 20} MiB; "
                                   "no chat completion is that long.", attempts=attempt)
        try:
            data = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise HttpBackendError("bad_response", f"The server at {url} answered with something that is not "
                                   f"JSON: {self._redact(repr(raw[:120]))}.", attempts=attempt) from exc
        if not isinstance(data, dict):
            raise HttpBackendError("bad_response", f"The server at {url} answered JSON that is not an object.")
        return data

    def _status_error(self, url: str, exc: urllib.error.HTTPError, attempt: int) -> HttpBackendError:
        try:
            detail = self._redact(exc.read(300).decode("utf-8", errors="replace"))
        except (OSError, http.client.HTTPException):
            detail = ""
        kind = "server_error" if exc.code >= 500 else "rate_limited" if exc.code == 429 else "client_error"
        hint = None
        if exc.code in (401, 403):
            hint = "Check the API key (NLAP_OPENAI_API_KEY or OPENAI_API_KEY)."
        elif exc.code == 404:
            hint = "Check the server URL (NLAP_OPENAI_BASE_URL, ending in /v1) and the model name (NLAP_OPENAI_MODEL)."
        error = HttpBackendError(kind, f"The server at {url} answered HTTP {exc.code}: {detail}", status=exc.code,
                                 attempts=attempt, hint=hint)
        error.retry_after = retry_after(exc.headers.get("Retry-After") if exc.headers else None)
        return error

    def _redact(self, text: str) -> str:
        """A server may echo the request's headers in an error body: the key never reaches a message."""
        key = self.config.api_key
        return text.replace(key, "<api key>") if key else text

    def _completion(self, reply: dict[str, Any], request: GenerationRequest, wall: float) -> Completion:
        try:
            choice = reply["choices"][0]
            text = choice["message"]["content"] or ""
            finish = choice.get("finish_reason") or "stop"
            if not isinstance(text, str):
                raise TypeError("content is not a string")
        except (KeyError, IndexError, TypeError, AttributeError) as exc:
            raise HttpBackendError("bad_response", f"The server's reply is not a chat completion: "
                                   f"{self._redact(json.dumps(reply)[:200])}") from exc
        usage = _table(reply, "usage")
        timings = _table(reply, "timings")  # llama.cpp's C++ server reports these; others do not
        prompt_tokens = _number(usage, "prompt_tokens", int)
        reused = _number(timings, "cache_n", int)
        prefill = _number(timings, "prompt_ms", float) / 1000
        decode = _number(timings, "predicted_ms", float) / 1000 if timings else wall
        parsed, error = request.constraint.check(text) if request.constraint else (None, None)
        return Completion(
            text=text, finish_reason="length" if finish == "length" else "stop", prompt_tokens=prompt_tokens,
            completion_tokens=_number(usage, "completion_tokens", int), prefill_seconds=prefill,
            decode_seconds=decode, prompt_tokens_evaluated=prompt_tokens - reused, prompt_tokens_reused=reused,
            backend=self.name, model=self.model_id, parsed=parsed,
            validation_error=str(error) if error else None, validation_kind=error.kind if error else None)

    def close(self) -> None:
        """Nothing to free: each request opens its own connection."""


def _seconds(text: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise BackendError(f"{name} must be a positive number of seconds, not {text!r}.")
    return value


def _table(reply: dict[str, Any], key: str) -> dict[str, Any]:
    value = reply.get(key)
    return value if isinstance(value, dict) else {}


def _number(table: dict[str, Any], key: str, kind: type[int] | type[float]) -> Any:
    """A count or duration from a reply's usage/timings; one that is missing or not a number reads as 0."""
    value = table.get(key, 0)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return kind(0)
    return kind(value)
