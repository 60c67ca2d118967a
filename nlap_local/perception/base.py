"""What every describer is: a frozen options dataclass with `describe(view, seed)`, chosen by name and options."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol, TypeVar, get_type_hints

from nlap_local.core.errors import NlapError, UnknownNameError
from nlap_local.core.registry import closest

if TYPE_CHECKING:
    from nlap_local.env.privileged import Privileged
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.description import EpisodeDescription


class DescriberError(NlapError):
    """A describer was given options it cannot use (a wrong value, an impossible probability)."""

    exit_code = 2


class Describer(Protocol):
    """Turns what an agent sees of an episode into the text the planner reads; `seed` feeds the describer's own
    randomness. Only a describer that says `needs_privileged` (ground truth, and what wraps it) is handed the
    benchmark's privileged side; every other one reads the view's pictures alone."""

    @property
    def needs_privileged(self) -> bool: ...

    def describe(self, view: EpisodeView, seed: int, privileged: Privileged | None = None) -> EpisodeDescription: ...


D = TypeVar("D")
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def options_of(describer: object) -> dict[str, Any]:
    """Every option of a configured describer (an options dataclass), by name, defaults included."""
    return {f.name: getattr(describer, f.name) for f in dataclasses.fields(describer)}  # type: ignore[arg-type]


def from_options(cls: type[D], name: str, options: Mapping[str, object]) -> D:
    """An instance of the options dataclass `cls`; strings (from the CLI) are converted to the field's type.

    An unknown option is an error that lists the known ones and suggests the closest.
    """
    hints = get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in options.items():
        if key not in fields:
            near = closest(key, fields)
            raise UnknownNameError(f"The '{name}' describer has no option '{key}'. Its options: "
                                   f"{', '.join(sorted(fields)) or 'none'}.",
                                   hint=f"Did you mean {' or '.join(repr(n) for n in near)}?" if near else None)
        values[key] = _convert(name, key, value, hints[key])
    return cls(**values)


def _convert(name: str, key: str, value: object, hint: object) -> object:
    if not isinstance(value, str):
        return value
    text = value.strip()
    args = [a for a in getattr(hint, "__args__", ()) if a is not type(None)]
    if args:  # an optional field: "none" or "auto" leaves it unset
        if text.lower() in ("none", "auto"):
            return None
        hint = args[0]
    try:
        if hint is bool:
            if text.lower() not in _TRUE + _FALSE:
                raise ValueError(text)
            return text.lower() in _TRUE
        if hint is float:
            return float(text)
        if hint is int:
            return int(text)
    except ValueError:
        raise DescriberError(f"Option '{key}' of the '{name}' describer must be a {getattr(hint, '__name__', hint)}, "
                             f"not {value!r}.") from None
    return value


def check_probability(name: str, key: str, value: float) -> None:
    """Probabilities must lie in [0, 1]."""
    if not 0.0 <= value <= 1.0:
        raise DescriberError(f"Option '{key}' of the '{name}' describer is a probability and must lie in [0, 1], "
                             f"not {value}.")
