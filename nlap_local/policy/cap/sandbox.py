"""Code-as-policies sandbox: runs a model-written program by walking its parsed AST under a whitelist and limits."""

from __future__ import annotations

import time

from nlap_local.policy.cap.interpreter import Interpreter
from nlap_local.policy.cap.limits import DEFAULT_LIMITS, Limits
from nlap_local.policy.cap.outcome import (
    ERROR,
    OK,
    REJECTED,
    RUNTIME_RULES,
    STATUSES,
    Halt,
    ProgramOutcome,
    clip,
    safe_str,
)
from nlap_local.policy.cap.subset import (
    BUILTIN_ARITY,
    BUILTINS,
    NOT_ALLOWED_PREFIX,
    STATIC_RULES,
    Checker,
    Reject,
    parse,
)
from nlap_local.policy.cap.values import Api, ApiCall, ObjectView

__all__ = [
    "BUILTINS",
    "BUILTIN_ARITY",
    "DEFAULT_LIMITS",
    "ERROR",
    "NOT_ALLOWED_PREFIX",
    "OK",
    "REJECTED",
    "RUNTIME_RULES",
    "STATIC_RULES",
    "STATUSES",
    "Api",
    "ApiCall",
    "Limits",
    "ObjectView",
    "ProgramOutcome",
    "run_program",
]


def run_program(source: str | bytes, api: Api, limits: Limits = DEFAULT_LIMITS) -> ProgramOutcome:
    """Check `source` against the subset, then run it under `limits`; never raises for any source."""
    start = time.perf_counter()
    interpreter: Interpreter | None = None
    try:
        try:
            tree = parse(source, limits)
            Checker(api.functions, api.values, limits).check(tree)
            ready = Interpreter(api, limits, start + limits.wall_seconds)
        except Reject as reject:
            return ProgramOutcome(
                REJECTED, reject.rule, reject.line, clip(reject.message), seconds=time.perf_counter() - start
            )
        except Exception as exc:
            # before the program runs, nothing but the sandbox (or an API changed since it was built) can fail
            return _finish(start, None, ERROR, "internal", f"sandbox bug: {type(exc).__name__}: {safe_str(exc)}")
        try:
            interpreter = ready
            interpreter.run(tree)
            return _finish(start, interpreter, OK, None, "")
        except Halt as halt:
            return _finish(start, interpreter, ERROR, halt.rule, halt.message)
        except (ArithmeticError, LookupError, TypeError, ValueError) as exc:
            # the program's own errors, as Python would raise them (a bug of ours can hide among them)
            return _finish(start, interpreter, ERROR, "runtime", f"{type(exc).__name__}: {safe_str(exc)}")
        except RecursionError:
            return _finish(start, interpreter, ERROR, "limit_depth", "nesting too deep for the interpreter")
        except MemoryError:
            return _finish(start, interpreter, ERROR, "limit_memory", "out of memory")
        except Exception as exc:
            message = f"sandbox bug: {type(exc).__name__}: {safe_str(exc)}"
            return _finish(start, interpreter, ERROR, "internal", message)
    except Exception:
        # building the outcome itself failed (e.g. memory ran out again while handling the first error)
        return ProgramOutcome(ERROR, "internal", None, "sandbox bug while reporting an outcome")


def _finish(
    start: float, interpreter: Interpreter | None, status: str, rule: str | None, message: str
) -> ProgramOutcome:
    if interpreter is None:
        return ProgramOutcome(status, rule, None, clip(message), seconds=time.perf_counter() - start)
    return ProgramOutcome(
        status, rule, interpreter.line if status == ERROR else None, clip(message), tuple(interpreter.calls),
        interpreter.statements, interpreter.iterations, time.perf_counter() - start,
    )

