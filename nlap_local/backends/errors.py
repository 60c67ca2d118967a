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


class HttpBackendError(BackendError):
    """An OpenAI-compatible server that failed; `kind` says how, so callers can classify it.

    kinds: "connection" (refused / reset, after retries), "timeout", "server_error" (5xx after retries),
    "client_error" (4xx, not retried), "bad_response" (not JSON, or not a chat completion).
    """

    def __init__(self, kind: str, message: str, status: int | None = None, attempts: int = 1) -> None:
        super().__init__(message)
        self.kind = kind
        self.status = status
        self.attempts = attempts


class ReplayMissError(BackendError):
    """A replay-only cache that holds no completion for a request."""
