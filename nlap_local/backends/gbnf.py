"""JSON Schema -> GBNF for llama.cpp servers, for the subset the kit uses; anything else raises.

llama-cpp-python's own converter ignores integer bounds and falls back to generic JSON on what it cannot
convert, so coordinates out of range would pass the grammar. This one encodes integer ranges exactly,
emits one-line JSON with Python's separators, and refuses unknown keywords instead of loosening.
"""

from __future__ import annotations

import json
from typing import Any

from nlap_local.backends.errors import ConstraintError

IGNORED = {"title", "description", "$schema", "$comment", "examples", "default", "x-guidance"}
KNOWN = {"type", "properties", "required", "additionalProperties", "items", "prefixItems", "minItems", "maxItems",
         "enum", "const", "minimum", "maximum", "minLength", "maxLength", "anyOf", "oneOf"} | IGNORED
STRING_CHAR = r'[^"\\\x00-\x1f] | "\\" ["\\/bfnrt]'


def schema_to_gbnf(schema: dict[str, Any], root: str = "root") -> str:
    """A GBNF grammar whose rule `root` matches exactly the JSON values `schema` allows (one line)."""
    builder = _Builder()
    body = builder.value(schema, "schema")
    rules = [f"{root} ::= {body}", *builder.rules,
             f"char ::= {STRING_CHAR}", 'string ::= "\\"" char* "\\""',
             'number ::= "-"? ([0-9] | [1-9] [0-9]*) ("." [0-9]+)? ([eE] [-+]? [0-9]+)?']
    return "\n".join(rules) + "\n"


class _Builder:
    def __init__(self) -> None:
        self.rules: list[str] = []

    def rule(self, body: str) -> str:
        name = f"r{len(self.rules)}"
        self.rules.append(f"{name} ::= {body}")
        return name

    def value(self, schema: Any, where: str) -> str:
        if schema is True or schema == {}:
            raise ConstraintError(f"GBNF: {where} allows any value; give it a type.")
        if not isinstance(schema, dict):
            raise ConstraintError(f"GBNF: {where} is not a schema object.")
        unknown = set(schema) - KNOWN
        if unknown:
            raise ConstraintError(f"GBNF: {where} uses {sorted(unknown)}, which this converter does not support.")
        if "const" in schema:
            return literal(json.dumps(schema["const"], ensure_ascii=False))
        if "enum" in schema:
            return "(" + " | ".join(literal(json.dumps(v, ensure_ascii=False)) for v in schema["enum"]) + ")"
        for key in ("anyOf", "oneOf"):
            if key in schema:
                return "(" + " | ".join(self.value(s, f"{where}/{key}/{i}") for i, s in enumerate(schema[key])) + ")"
        kind = schema.get("type")
        if isinstance(kind, list):
            return "(" + " | ".join(self.value({**schema, "type": k}, where) for k in kind) + ")"
        if kind == "object":
            return self.object(schema, where)
        if kind == "array":
            return self.array(schema, where)
        if kind == "integer":
            return self.rule(integer_range(schema.get("minimum"), schema.get("maximum"), where))
        if kind == "string":
            low, high = schema.get("minLength", 0), schema.get("maxLength")
            reps = f"char{{{low},{high}}}" if high is not None else f"char{{{low},}}"
            return f'"\\"" {reps} "\\""' if (low or high is not None) else "string"
        simple = {"number": "number", "boolean": '("true" | "false")', "null": '"null"'}
        if kind in simple:
            return simple[kind]
        raise ConstraintError(f"GBNF: {where} has type {kind!r}, which this converter does not support.")

    def object(self, schema: dict[str, Any], where: str) -> str:
        properties = schema.get("properties", {})
        required = schema.get("required", [])
        if schema.get("additionalProperties", False) not in (False,) and properties:
            # Extra keys cannot be expressed in order-fixed GBNF; refuse rather than allow anything.
            raise ConstraintError(f"GBNF: {where} must set additionalProperties to false.")
        if set(properties) != set(required):
            raise ConstraintError(f"GBNF: every property of {where} must be required (optional keys are not "
                                  "supported by this converter).")
        parts = [f'{literal(json.dumps(key) + ": ")} {self.value(sub, f"{where}/{key}")}' for key, sub in properties.items()]
        return '"{" ' + ' ", " '.join(parts) + ' "}"' if parts else '"{}"'

    def array(self, schema: dict[str, Any], where: str) -> str:
        low, high = schema.get("minItems", 0), schema.get("maxItems")
        if high is not None and high < low:
            raise ConstraintError(f"GBNF: {where} has maxItems < minItems.")
        if high == 0:
            return '"[]"'
        prefix = schema.get("prefixItems", [])[: high if high is not None else None]
        heads = [self.rule(self.value(s, f"{where}/prefixItems/{i}")) for i, s in enumerate(prefix)]
        if schema.get("items") is False:
            item, high = None, len(heads) if high is None else min(high, len(heads))
        else:
            item = self.rule(self.value(schema.get("items", {}), f"{where}/items"))
        # elements 0 .. k-1 follow prefixItems, the rest `items`; element i is optional once i >= minItems
        k = len(heads)
        tail = "" if item is None else \
            f'("," " " {item}){{{max(low - k, 0) if k else max(low - 1, 0)},{"" if high is None else high - max(k, 1)}}}'
        for i in range(k - 1, 0, -1):
            step = f'"," " " {heads[i]} {tail}'.strip()
            tail = f"({step})" if i < low else f"({step})?"
        first = heads[0] if heads else item
        body = f'"[" {first} {tail} "]"'.replace("  ", " ")
        return body if low > 0 else f'("[]" | {body})'


def literal(text: str) -> str:
    """A GBNF string literal."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def integer_range(low: int | None, high: int | None, where: str) -> str:
    """GBNF for the integers in [low, high] (either bound may be open), without leading zeros."""
    if low is not None and high is not None and low > high:
        raise ConstraintError(f"GBNF: {where} has minimum > maximum.")
    if low is None or high is None:
        if low is not None and low >= 0:
            return " | ".join([*_nonneg(low, 10 ** len(str(low)) - 1), f"[1-9] [0-9]{{{len(str(low))},}}"])
        return '"-"? ("0" | [1-9] [0-9]*)'
    alternatives = []
    if low < 0:
        alternatives += [f'"-" ({p})' for p in _nonneg(max(1, -high if high < 0 else 1), -low)]
    if high >= 0:
        alternatives += _nonneg(max(low, 0), high)
    return " | ".join(f"({a})" for a in alternatives)


def _nonneg(low: int, high: int) -> list[str]:
    """Digit patterns for low..high, split by number of digits."""
    patterns = []
    while low <= high:
        top = min(high, 10 ** len(str(low)) - 1)  # stay within one digit count
        patterns += _same_length(str(low), str(top))
        low = top + 1
    return patterns


def _same_length(a: str, b: str) -> list[str]:
    if a == b:
        return [literal(a)]
    if len(a) == 1:
        return [f"[{a}-{b}]"]
    if a[0] == b[0]:
        return [f"{literal(a[0])} ({p})" for p in [" | ".join(_same_length(a[1:], b[1:]))]]
    n = len(a) - 1
    out = [f"{literal(a[0])} ({' | '.join(_same_length(a[1:], '9' * n))})"]
    if int(b[0]) - int(a[0]) > 1:
        out.append(f"[{int(a[0]) + 1}-{int(b[0]) - 1}] [0-9]{{{n}}}")
    out.append(f"{literal(b[0])} ({' | '.join(_same_length('0' * n, b[1:]))})")
    return out
