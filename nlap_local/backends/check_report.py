"""The report `check_backend` returns: one line per check (pass, fail or skip) with its reason."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.errors import BackendError

Status = Literal["pass", "fail", "skip"]


class BackendCheckError(BackendError):
    """A backend that failed `check_backend`; the message is the whole report."""


@dataclass(frozen=True)
class CheckResult:
    """One conformance check: its name, the outcome and why (what was found, or why it did not apply)."""

    name: str
    status: Status
    reason: str


@dataclass(frozen=True)
class BackendReport:
    """Every check run on one backend, in order."""

    backend: str
    model_id: str
    capabilities: Capabilities | None  # None: the backend has no readable capabilities record
    results: tuple[CheckResult, ...]

    @property
    def ok(self) -> bool:
        """True when no check failed (skipped ones do not count against it)."""
        return not self.failures

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        """The failed checks."""
        return tuple(r for r in self.results if r.status == "fail")

    def result(self, name: str) -> CheckResult:
        """The check called `name`."""
        for r in self.results:
            if r.name == name:
                return r
        raise KeyError(f"no check named {name!r}; checks: {', '.join(r.name for r in self.results)}")

    def __str__(self) -> str:
        counts = {s: sum(r.status == s for r in self.results) for s in ("pass", "fail", "skip")}
        width = max((len(r.name) for r in self.results), default=0)
        lines = [f"check_backend {self.backend} ({self.model_id}): {counts['pass']} passed, {counts['fail']} failed, "
                 f"{counts['skip']} skipped"]
        lines += [f"  {r.status.upper() if r.status == 'fail' else r.status:<4}  {r.name:<{width}}  {r.reason}"
                  for r in self.results]
        return "\n".join(lines)

    def raise_for_failures(self) -> None:
        """Raise BackendCheckError, with the whole report as its message, if any check failed."""
        if not self.ok:
            names = ", ".join(r.name for r in self.failures)
            raise BackendCheckError(f"{self}\n", hint=f"Fix the failed checks ({names}) and run check_backend again.")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form."""
        return {"backend": self.backend, "model_id": self.model_id, "ok": self.ok,
                "capabilities": self.capabilities.to_dict() if self.capabilities else None,
                "results": [{"name": r.name, "status": r.status, "reason": r.reason} for r in self.results]}
