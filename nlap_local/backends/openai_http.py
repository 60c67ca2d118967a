"""The OpenAI-compatible HTTP backend: any /v1/chat/completions server, with retries and a constraint dialect."""

from __future__ import annotations

import http.client
import json
import os
import socket
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from typing import Any

from nlap_local.backends.errors import BackendError, HttpBackendError
from nlap_local.backends.http_dialects import LLAMA_FAMILY, check_dialect, constraint_fields
from nlap_local.backends.protocol import Completion, GenerationRequest

ENV_PREFIX = "NLAP_OPENAI_"


@dataclass(frozen=True)
class HttpConfig:
    """Where the server is and how to talk to it. The API key is never printed (repr=False)."""

    base_url: str  # e.g. "http://127.0.0.1:8000/v1"
    model: str
    api_key: str | None = field(default=None, repr=False)
    dialect: str = "json_schema"
    timeout_s: float = 120.0
    max_retries: int = 3  # extra attempts after the first, on connection errors and 5xx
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
            "timeout_s": float(env.get(f"{ENV_PREFIX}TIMEOUT", "120")),
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        if not values["base_url"] or not values["model"]:
            raise BackendError("The HTTP backend needs a server URL and a model name.",
                               hint=f"Set {ENV_PREFIX}BASE_URL (like http://127.0.0.1:8000/v1) and "
                                    f"{ENV_PREFIX}MODEL, or pass them explicitly.")
        return cls(**values)


class OpenAIHttpBackend:
    """Chat completions over HTTP. Knows nothing of the server's weights, so `model_sha256` is caller-supplied."""

    name = "openai_http"

    def __init__(self, config: HttpConfig, model_id: str | None = None, model_sha256: str = "") -> None:
        self.config = config
        self.model_id = model_id or config.model
        self.model_sha256 = model_sha256

    def body(self, request: GenerationRequest) -> dict[str, Any]:
        """The JSON body sent for `request` (the constraint in this server's dialect)."""
        s = request.sampling
        body: dict[str, Any] = {
            "model": self.config.model,
            "messages": [{"role": m.role, "content": m.content} for m in request.messages],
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

    def _post_with_retries(self, path: str, payload: bytes) -> dict[str, Any]:
        attempts = 1 + max(0, self.config.max_retries)
        last: HttpBackendError | None = None
        for attempt in range(1, attempts + 1):
            try:
                return self._post(path, payload, attempt)
            except HttpBackendError as exc:
                if exc.kind not in ("connection", "server_error"):
                    raise
                last = exc
                if attempt < attempts:
                    time.sleep(self.config.backoff_s * 2 ** (attempt - 1))
        assert last is not None
        raise HttpBackendError(last.kind, f"{last.message} (gave up after {attempts} attempts)",
                               status=last.status, attempts=attempts)

    def _post(self, path: str, payload: bytes, attempt: int) -> dict[str, Any]:
        url = self.config.base_url.rstrip("/") + path
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.config.api_key:
            headers["Authorization"] = f"Bearer {self.config.api_key}"
        http_request = urllib.request.Request(url, data=payload, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(http_request, timeout=self.config.timeout_s) as response:
                raw = response.read()
        except urllib.error.HTTPError as exc:
            detail = exc.read()[:300].decode("utf-8", errors="replace")
            kind = "server_error" if exc.code >= 500 else "client_error"
            raise HttpBackendError(kind, f"The server at {url} answered HTTP {exc.code}: {detail}",
                                   status=exc.code, attempts=attempt) from exc
        except TimeoutError as exc:
            raise HttpBackendError("timeout", f"The server at {url} did not answer within "
                                   f"{self.config.timeout_s:g} s.", attempts=attempt) from exc
        except urllib.error.URLError as exc:
            if isinstance(exc.reason, TimeoutError | socket.timeout):
                raise HttpBackendError("timeout", f"The server at {url} did not answer within "
                                       f"{self.config.timeout_s:g} s.", attempts=attempt) from exc
            raise HttpBackendError("connection", f"Could not reach {url}: {exc.reason}.", attempts=attempt) from exc
        except (ConnectionError, http.client.HTTPException) as exc:
            raise HttpBackendError("connection", f"The connection to {url} failed: {exc!r}.", attempts=attempt) from exc
        try:
            data = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise HttpBackendError("bad_response", f"The server at {url} answered with something that is not "
                                   f"JSON: {raw[:120]!r}.", attempts=attempt) from exc
        if not isinstance(data, dict):
            raise HttpBackendError("bad_response", f"The server at {url} answered JSON that is not an object.")
        return data

    def _completion(self, reply: dict[str, Any], request: GenerationRequest, wall: float) -> Completion:
        try:
            choice = reply["choices"][0]
            text = choice["message"]["content"] or ""
            finish = choice.get("finish_reason") or "stop"
        except (KeyError, IndexError, TypeError) as exc:
            raise HttpBackendError("bad_response", f"The server's reply is not a chat completion: "
                                   f"{json.dumps(reply)[:200]}") from exc
        usage = reply.get("usage") or {}
        timings = reply.get("timings") or {}  # llama.cpp's C++ server reports these; others do not
        prompt_tokens = int(usage.get("prompt_tokens", 0))
        reused = int(timings.get("cache_n", 0))
        prefill = float(timings.get("prompt_ms", 0.0)) / 1000
        decode = float(timings.get("predicted_ms", 0.0)) / 1000 if timings else wall
        parsed, error = request.constraint.check(text) if request.constraint else (None, None)
        return Completion(
            text=text, finish_reason="length" if finish == "length" else "stop", prompt_tokens=prompt_tokens,
            completion_tokens=int(usage.get("completion_tokens", 0)), prefill_seconds=prefill,
            decode_seconds=decode, prompt_tokens_evaluated=prompt_tokens - reused, prompt_tokens_reused=reused,
            backend=self.name, model=self.model_id, parsed=parsed,
            validation_error=str(error) if error else None, validation_kind=error.kind if error else None)

    def close(self) -> None:
        """Nothing to free: each request opens its own connection."""
