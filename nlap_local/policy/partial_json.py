"""Read the finished parts of a JSON object that is still being written (for constraints that tighten)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

_DECODER = json.JSONDecoder()
_SEPARATORS = ", :\n\t"


@dataclass(frozen=True)
class PartialObject:
    """A top-level object so far: the fields whose values are complete (in written order), the key whose
    value is being written (None: none yet) and, when that value is an array, its complete items."""

    fields: dict[str, Any] = field(default_factory=dict)
    open_key: str | None = None
    open_items: tuple[Any, ...] = ()


def _skip(text: str, i: int) -> int:
    while i < len(text) and text[i] in _SEPARATORS:
        i += 1
    return i


def _value(text: str, i: int) -> tuple[Any, int] | None:
    """The JSON value at `i` and where it ends, or None if it is not complete yet. A number is complete
    only when something follows it (its digits may go on)."""
    try:
        value, end = _DECODER.raw_decode(text, i)
    except ValueError:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and end >= len(text):
        return None
    return value, end


def read_partial(text: str, start: int = 0) -> PartialObject:
    """The finished parts of the object that begins at `text[start]` (an empty result if none begins)."""
    i = _skip(text, start)
    if not text.startswith("{", i):
        return PartialObject()
    i += 1
    fields: dict[str, Any] = {}
    while True:
        i = _skip(text, i)
        if i >= len(text) or text[i] == "}":
            return PartialObject(fields)
        key = _value(text, i)
        if key is None or not isinstance(key[0], str):
            return PartialObject(fields)
        name, i = key
        i = _skip(text, i)
        value = _value(text, i)
        if value is not None:
            fields[name], i = value
            continue
        items: list[Any] = []
        if text.startswith("[", i):
            i += 1
            while True:
                i = _skip(text, i)
                item = _value(text, i)
                if item is None:
                    break
                items.append(item[0])
                i = item[1]
        return PartialObject(fields, name, tuple(items))
