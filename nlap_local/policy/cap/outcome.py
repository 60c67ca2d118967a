"""How a sandboxed run ends: its status, the outcome record and the bounded messages in it."""

from __future__ import annotations

from dataclasses import dataclass

from nlap_local.policy.cap.values import ApiCall

OK = "ok"
REJECTED = "program_rejected"
ERROR = "program_error"
STATUSES = frozenset({OK, REJECTED, ERROR})

# Rules a program_error outcome names; "runtime" is an ordinary Python error (ZeroDivisionError, IndexError...).
RUNTIME_RULES = frozenset({
    "runtime", "unsupported", "attribute", "unknown_name", "api_error", "internal",
    "limit_statements", "limit_iterations", "limit_actions", "limit_sequence", "limit_int", "limit_depth",
    "limit_memory", "limit_time",
})

_MESSAGE_CHARS = 300


class Halt(Exception):
    """Ends a run as a program_error with `rule` (one of RUNTIME_RULES)."""

    def __init__(self, rule: str, message: str) -> None:
        super().__init__(message)
        self.rule, self.message = rule, message


@dataclass(frozen=True)
class ProgramOutcome:
    """How a run ended. `calls` holds every API call that returned, in order, also when the run stopped early."""

    status: str
    rule: str | None
    line: int | None
    message: str
    calls: tuple[ApiCall, ...] = ()
    statements: int = 0
    iterations: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == OK

    @property
    def actions(self) -> tuple[ApiCall, ...]:
        return tuple(call for call in self.calls if call.action)


def clip(message: str) -> str:
    return message if len(message) <= _MESSAGE_CHARS else message[: _MESSAGE_CHARS - 3] + "..."


def safe_str(exc: BaseException) -> str:
    try:
        return clip(str(exc))
    except Exception:
        return "(unprintable)"

