"""Strict TOML loading: syntax errors, unknown keys and missing fields name the file and line."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from nlap_local.core.errors import ConfigError
from nlap_local.core.registry import closest


def load_toml(path: Path) -> tuple[dict[str, Any], str]:
    """Parse a TOML file; returns (data, text). A syntax error becomes a ConfigError naming the file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"Cannot read {path}: {exc.strerror or exc}.") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not UTF-8 text ({exc.reason} at byte {exc.start}).") from exc
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        at = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        where = f"{path}:{at.group(1)}" if at else str(path)
        raise ConfigError(f"{where}: invalid TOML: {exc}.") from exc


def line_of_value(text: str, value: str) -> int | None:
    """1-based line where the string `value` first appears quoted, if it does."""
    for number, line in enumerate(text.splitlines(), start=1):
        if f'"{value}"' in line or f"'{value}'" in line:
            return number
    return None


HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def _table_lines(lines: list[str], table: str) -> range | None:
    """The line indexes of one table's body: "" is the top level, "decoding" a [decoding] table,
    "sources[1]" the second [[sources]] entry; None if the text has no such header."""
    headers = [(i, m.group(1)) for i, line in enumerate(lines) if (m := HEADER.match(line))]
    ends = [i for i, _ in headers[1:]] + [len(lines)]
    if not table:
        return range(0, headers[0][0] if headers else len(lines))
    # "t.u" is a dotted table; "sources[0].parts[0]" an inline table inside an array entry, whose lines
    # are that entry's
    found = re.match(r"([^\[]+)\[(\d+)\]", table)
    name, wanted = (found.group(1), int(found.group(2))) if found else (table, 0)
    spans = [range(i + 1, end) for (i, header), end in zip(headers, ends, strict=True) if header == name]
    return spans[wanted] if wanted < len(spans) else None


def line_of(text: str, key: str, table: str = "") -> int | None:
    """1-based line where `key` is assigned or opens a table, looked for first inside `table` (as a
    TableReader names it: "", "decoding", "sources[1]"), then anywhere."""
    pattern = re.compile(rf"^\s*(\[\[?\s*)?[\"']?{re.escape(key)}[\"']?\s*(=|\]|\.)")
    lines = text.splitlines()
    span = _table_lines(lines, table)
    for indexes in ([span] if span is not None else []) + [range(len(lines))]:
        for i in indexes:
            if pattern.match(lines[i]):
                return i + 1
    return None


class TableReader:
    """Reads one TOML table with a declared set of keys; every complaint names file, line and key."""

    def __init__(self, path: Path, text: str, data: Mapping[str, Any], where: str = ""):
        self.path = path
        self.text = text
        self.data = data
        self.where = where

    def _location(self, key: str) -> str:
        line = line_of(self.text, key, self.where)
        return f"{self.path}:{line}" if line else str(self.path)

    def fail(self, key: str, problem: str) -> ConfigError:
        label = f"{self.where}.{key}" if self.where else key
        return ConfigError(f"{self._location(key)}: '{label}' {problem}.")

    def check_keys(self, allowed: Iterable[str]) -> None:
        allowed = list(allowed)
        for key in self.data:
            if key not in allowed:
                near = closest(key, allowed)
                hint = f" (did you mean {' or '.join(repr(n) for n in near)}?)" if near else ""
                raise self.fail(key, f"is not a known key{hint}; known keys: {', '.join(allowed)}")

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ..., *, required: bool = False) -> Any:
        if key not in self.data:
            if required or default is ...:
                label = f"{self.where}.{key}" if self.where else key
                raise ConfigError(f"{self.path}: missing required field '{label}'.")
            return default
        value = self.data[key]
        # bool is an int subclass; a boolean where a number is expected is a mistake
        if isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
            raise self.fail(key, f"must be {_type_name(kind)}, not a boolean")
        if not isinstance(value, kind):
            raise self.fail(key, f"must be {_type_name(kind)}, not {type(value).__name__} {value!r}")
        return value

    def sub(self, key: str, data: Mapping[str, Any]) -> TableReader:
        where = f"{self.where}.{key}" if self.where else key
        return TableReader(self.path, self.text, data, where)


def _type_name(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
             list: "a list", dict: "a table"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)
