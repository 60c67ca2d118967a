"""Explicit registries of lazy "module:attr" strings; unknown names suggest the closest ones."""

from __future__ import annotations

import contextlib
import difflib
import importlib
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from nlap_local.core.errors import UnknownNameError


def closest(name: str, choices: Iterable[str], n: int = 3) -> list[str]:
    """The names of `choices` most similar to `name`, best first.

    A candidate is also compared by its prefix of the same length, so a short or misspelt
    name ("smolm2") still finds the long id it starts like.
    """
    scored = []
    for candidate in choices:
        whole = difflib.SequenceMatcher(None, name, candidate).ratio()
        prefix = difflib.SequenceMatcher(None, name, candidate[: len(name) + 1]).ratio()
        contained = 0.9 if name and (name in candidate or candidate in name) else 0.0
        score = max(whole, prefix, contained)
        if score >= 0.6:
            scored.append((-score, candidate))
    return [candidate for _, candidate in sorted(scored)[:n]]


def unknown_name(kind: str, name: str, choices: Iterable[str]) -> UnknownNameError:
    """The error for a name that is not in a table, with the closest suggestions."""
    pool = sorted(choices)
    near = closest(name, pool)
    hint = f"Did you mean {' or '.join(repr(c) for c in near)}?" if near else ""
    listing = ", ".join(pool) if len(pool) <= 20 else f"{len(pool)} names"
    error = UnknownNameError(f"Unknown {kind} '{name}'. Known: {listing}.", hint=hint or None)
    error.name = name
    return error


def load_attr(target: str) -> Any:
    """Import "package.module:attr" and return the attribute."""
    module_name, _, attr = target.partition(":")
    if not attr:
        raise ValueError(f"lazy target {target!r} must look like 'module:attr'")
    return getattr(importlib.import_module(module_name), attr)


class LazyRegistry(Mapping[str, str]):
    """A fixed table name -> "module:attr", resolved on demand; aliases map old names to ids."""

    def __init__(self, kind: str, table: Mapping[str, str], aliases: Mapping[str, str] | None = None):
        self.kind = kind
        self._table = dict(table)
        self._aliases = dict(aliases or {})
        clash = set(self._table) & set(self._aliases)
        if clash:
            raise ValueError(f"{kind} names used both as id and alias: {sorted(clash)}")
        dangling = {a: t for a, t in self._aliases.items() if t not in self._table}
        if dangling:
            raise ValueError(f"{kind} aliases point at unknown ids: {dangling}")

    def __getitem__(self, name: str) -> str:
        return self._table[self.canonical(name)]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table)

    def __len__(self) -> int:
        return len(self._table)

    # Mapping's `in` and `get` go through __getitem__, whose unknown-name error is not a KeyError
    def __contains__(self, name: object) -> bool:
        return name in self._table or name in self._aliases

    def get(self, name: str, default: Any = None) -> Any:
        return self._table[self.canonical(name)] if name in self else default

    def canonical(self, name: str) -> str:
        """The id for `name` (an id or an alias); raises UnknownNameError with suggestions."""
        if name in self._table:
            return name
        if name in self._aliases:
            return self._aliases[name]
        raise unknown_name(self.kind, name, [*self._table, *self._aliases])

    def load(self, name: str) -> Any:
        """Import and return the object registered under `name`."""
        return load_attr(self[name])

    @contextlib.contextmanager
    def registered(self, name: str, target: str) -> Iterator[None]:
        """`name` -> `target` as the table's last entry while the block runs: an entry under test."""
        if name in self:
            raise ValueError(f"{self.kind} name {name!r} is already registered")
        self._table[name] = target
        try:
            yield
        finally:
            del self._table[name]
