"""The kit's error types: each carries a one-paragraph message a user can act on."""

from __future__ import annotations


class NlapError(Exception):
    """An expected failure with a message meant for the user (the CLI prints it, no traceback).

    `hint` says how to fix it; it is appended to the message as its last sentence.
    """

    exit_code = 1

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message} {self.hint}"

    def __reduce__(self) -> tuple[object, ...]:
        # Errors cross from baseline worker processes; keep message, hint and any extra attributes,
        # whatever arguments a subclass's __init__ takes.
        return _rebuild, (type(self), dict(self.__dict__))


def _rebuild(cls: type[NlapError], state: dict[str, object]) -> NlapError:
    error = cls.__new__(cls)
    Exception.__init__(error, state.get("message"))
    error.__dict__.update(state)
    return error


class UnknownNameError(NlapError):
    """A name (task, model, condition, ...) that is not in its table; `name` is the one asked for."""

    exit_code = 2
    name: str | None = None


class ConfigError(NlapError):
    """A malformed configuration file (model entry, sweep, prompt condition)."""

    exit_code = 2


class MissingExtraError(NlapError):
    """An optional dependency is not installed; the hint names the extra that brings it."""

    def __init__(self, module: str, extra: str, purpose: str) -> None:
        super().__init__(
            f"{purpose} needs the Python package '{module}', which is not installed.",
            hint=f"Install it with: pip install 'nlap-local[{extra}]'  (or `make test` / `make reproduce-small`).",
        )
        self.module = module
        self.extra = extra


class ModelFileError(NlapError):
    """A model file that is missing, truncated, corrupt or has the wrong checksum."""


class CacheError(NlapError):
    """A cache folder (NLAP_HOME) or run folder that cannot be written."""


class FetchError(NlapError):
    """A model source that could not be fetched (offline, package missing, member not in the wheel)."""
