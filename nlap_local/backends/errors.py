"""Errors of the backends layer: constraint compilation, output validation, backend and HTTP failures."""

from __future__ import annotations

from nlap_local.core.errors import NlapError


class ConstraintError(NlapError):
    """An output constraint that cannot be compiled for a backend; never silently dropped."""

    exit_code = 2


class OutputValidationError(NlapError):
    """Generated text that does not satisfy its constraint; `kind` classifies why."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind  # "no_delimiter" | "invalid_json" | "schema"


class BackendError(NlapError):
    """A backend that could not load its model or produce a completion."""


class ContextWindowFull(BackendError):
    """A request whose prompt plus max_tokens does not fit the loaded context window (a closed loop's growing
    conversation ends its episode on it; elsewhere it is a setting to change)."""


CONTEXT_HINT = ("Load a larger context window (`n_ctx` in the sweep file, `nlap eval --n-ctx N`, or "
                "LocalOptions(n_ctx=N) from code; never past the model's own), or lower max_tokens.")


class HttpBackendError(BackendError):
    """An OpenAI-compatible server that failed; `kind` says how, so callers can classify it.

    kinds: "connection" (refused / reset, after retries), "timeout" (no complete answer within the
    deadline), "server_error" (5xx after retries), "rate_limited" (429 after retries), "client_error" (other
    4xx, not retried), "bad_response" (not JSON, not a chat completion, or too large).
    """

    retry_after: float | None = None  # seconds a 429 / 503 asked the client to wait

    def __init__(self, kind: str, message: str, status: int | None = None, attempts: int = 1,
                 hint: str | None = None) -> None:
        super().__init__(message, hint)
        self.kind = kind
        self.status = status
        self.attempts = attempts

    @property
    def fatal(self) -> bool:
        """A wrong key, URL or model name: every request would fail alike, so a sweep stops instead."""
        return self.kind == "client_error" and self.status in (401, 403, 404)


class ReplayMissError(BackendError):
    """A replay-only cache that holds no completion for a request."""


class ModelReferenceError(NlapError):
    """A model reference (a file, a folder or a server model) that names nothing the kit can run."""

    exit_code = 2


class ModelServerUnreachable(ModelReferenceError):
    """A server model whose server does not answer (nothing listens there, or it is not an OpenAI-style API)."""

    exit_code = 1
