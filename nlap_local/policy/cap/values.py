"""The plain data a sandboxed program sees: object views, the API, the calls it makes, and how values are copied."""

from __future__ import annotations

import keyword
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from nlap_local.policy.cap.subset import BUILTINS

_TRUSTED_DEPTH = 100  # how deep the API's own data may nest; a guard against cycles, not a policy


class ObjectView:
    """An immutable record of plain data, the only value a program may read attributes of (`obj.centre`).

    Fields are public identifiers; values are None, bool, int, float, str, lists/tuples/dicts of those, or other
    ObjectViews. A program reading a field gets a fresh copy; our own code reads fields as attributes too."""

    __slots__ = ("_fields", "_hash")
    _fields: dict[str, Any]
    _hash: int

    def __init__(self, **fields: Any) -> None:
        for name in fields:
            if not is_public_identifier(name) or name == "as_dict":
                raise ValueError(f"ObjectView field {name!r} must be a public identifier")
        copied = {name: plain(value) for name, value in fields.items()}
        object.__setattr__(self, "_fields", copied)
        object.__setattr__(self, "_hash", hash(freeze(copied)))

    def __getattr__(self, name: str) -> Any:
        fields = object.__getattribute__(self, "_fields")
        if name in fields:
            return plain(fields[name])
        raise AttributeError(f"ObjectView has no field {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ObjectView is immutable")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("ObjectView is immutable")

    def as_dict(self) -> dict[str, Any]:
        """A copy of the fields."""
        return {name: plain(value) for name, value in self._fields.items()}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObjectView):
            return NotImplemented
        return self._fields == other._fields

    def __hash__(self) -> int:
        return self._hash

    def __repr__(self) -> str:
        inner = ", ".join(f"{name}={value!r}" for name, value in self._fields.items())
        return f"ObjectView({inner})"

    def __copy__(self) -> ObjectView:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> ObjectView:
        return self

    def __reduce__(self) -> tuple[Any, ...]:
        return (_view_from_fields, (self.as_dict(),))


def _view_from_fields(fields: dict[str, Any]) -> ObjectView:
    return ObjectView(**fields)


@dataclass(frozen=True)
class Api:
    """What a program sees: `values` it may read by name (copied for each run, so a program never changes them),
    `functions` it may call by name (never read as values), and which of those are `actions` (max_actions)."""

    values: Mapping[str, Any] = field(default_factory=dict)
    functions: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    actions: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        for name in [*self.values, *self.functions]:
            if not isinstance(name, str) or not is_public_identifier(name):
                raise ValueError(f"API name {name!r} must be a public identifier")
            if name in BUILTINS:
                raise ValueError(f"API name {name!r} shadows an allowed builtin")
        if both := set(self.values) & set(self.functions):
            raise ValueError(f"API names both values and functions: {sorted(both)}")
        if stray := set(self.actions) - set(self.functions):
            raise ValueError(f"actions that are not functions: {sorted(stray)}")
        for name, fn in self.functions.items():
            if not callable(fn):
                raise TypeError(f"API function {name!r} is not callable")
        for value in self.values.values():
            plain(value)


@dataclass(frozen=True)
class ApiCall:
    """One API function call a program made: arguments as passed (copies), the line, and whether it is an action."""

    name: str
    args: tuple[Any, ...]
    kwargs: Mapping[str, Any]
    line: int
    action: bool



def is_public_identifier(name: str) -> bool:
    return name.isidentifier() and not keyword.iskeyword(name) and not name.startswith("_")



ATOMS: frozenset[type] = frozenset({type(None), bool, int, float, str, ObjectView})
NUMBERS: frozenset[type] = frozenset({bool, int, float})
INTS: frozenset[type] = frozenset({bool, int})
SEQUENCES: frozenset[type] = frozenset({str, list, tuple})
DEEP: frozenset[type] = frozenset({list, tuple, dict, ObjectView})
NUMBERS_OR_NONE: frozenset[type] = frozenset({bool, int, float, type(None)})


def plain(value: Any, depth: int = _TRUSTED_DEPTH) -> Any:
    """A copy of the API's own data in exact plain types (subclasses such as numpy floats converted), or TypeError."""
    kind = type(value)
    if kind in ATOMS:
        return value
    if depth <= 0:
        raise ValueError("plain data nests too deeply (a cycle?)")
    if isinstance(value, list):
        return [plain(item, depth - 1) for item in value]
    if isinstance(value, tuple):
        items = tuple(plain(item, depth - 1) for item in value)
        if kind is tuple and all(a is b for a, b in zip(items, value, strict=True)):
            return value
        return items
    if isinstance(value, dict):
        return {plain(key, depth - 1): plain(item, depth - 1) for key, item in value.items()}
    if isinstance(value, bool):
        return bool(value)
    if isinstance(value, int):
        return int.__index__(value)
    if isinstance(value, float):
        return float.__float__(value)
    if isinstance(value, str):
        return str.__str__(value)
    raise TypeError(f"not plain data: {kind.__name__}")


def freeze(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(freeze(item) for item in value)
    if isinstance(value, dict):
        return frozenset((key, freeze(item)) for key, item in value.items())
    return value


def type_name(value: Any) -> str:
    return type(value).__name__


def estimated_bytes(value: Any) -> int:
    # a rough upper estimate in bytes, counting each element's own object too (CPython's 8-byte pointers, small ints)
    kind = type(value)
    if kind is str:
        return 49 + len(value) * (1 if value.isascii() else 4)
    if kind is dict:
        return 232 + 100 * len(value)
    if kind in (list, tuple):
        return sequence_bytes(len(value))
    return 32


def sequence_bytes(length: int) -> int:
    """estimated_bytes of a list or tuple of `length` items, before it is made."""
    return 64 + 40 * length
