"""The backend-neutral output constraint: a JSON Schema (optionally after free reasoning) or a whole Lark grammar."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

from nlap_local.backends.errors import ConstraintError, OutputValidationError

DEFAULT_DELIMITER = "```json\n"


def schema_problem(schema_json: str) -> str | None:
    """Why the schema (JSON text) is no JSON Schema (draft 2020-12), or None if it is one.

    jsonschema-rs gives the verdict in microseconds; jsonschema takes 40-100 ms to check a plan schema against
    the meta-schema (a third of a perfect-text episode's time) and says where a bad one goes wrong, so it
    checks what jsonschema-rs refuses, and every schema with a regular expression, which only it checks."""
    import jsonschema_rs
    from jsonschema import Draft202012Validator
    from jsonschema.exceptions import SchemaError

    schema = json.loads(schema_json)
    if '"pattern' not in schema_json and jsonschema_rs.meta.is_valid(schema):
        return None
    try:
        Draft202012Validator.check_schema(schema)
    except SchemaError as exc:
        return f"{exc.message} (at {'/'.join(str(p) for p in exc.path) or 'the top'})"
    try:
        jsonschema_rs.meta.validate(schema)
    except jsonschema_rs.ValidationError as exc:
        return str(exc).splitlines()[0]
    return None


@dataclass(frozen=True)
class ReasoningPrefix:
    """Free text before the JSON, ended by `delimiter` (mode b: "think, then answer in one grammar").

    The text is bounded by `max_chars`, which also bounds its tokens. (A token bound on the llguidance
    lexeme would end the text without forcing the delimiter, so the bound is in characters.) The delimiter
    cannot occur inside the reasoning: its first occurrence ends it.
    """

    delimiter: str = DEFAULT_DELIMITER
    max_chars: int = 1200

    def __post_init__(self) -> None:
        if not self.delimiter.strip():
            raise ConstraintError("The reasoning delimiter must contain a visible character.")
        if any(ord(c) > 126 or (ord(c) < 32 and c not in "\n\t") for c in self.delimiter):
            raise ConstraintError(f"The reasoning delimiter {self.delimiter!r} must be printable ASCII.")
        if self.max_chars <= 0:
            raise ConstraintError("The reasoning bound max_chars must be positive.")


@runtime_checkable
class Staging(Protocol):
    """Rules that tighten a constraint as the output is written: what may come next depends on what came.

    A JSON Schema cannot say "the action names the id the table matched" or "a second pick starts where the
    first put the object". A staging object can: `refine(text)` gives the constraint for the rest of an
    output that starts with `text`, and the local backends switch to it as they decode (the text so far is
    replayed into the new grammar, which must accept it). It must be hashable (constraints are cache keys).
    Over HTTP only the static schema reaches the server; `check` then finds what broke the rules.
    """

    def refine(self, text: str) -> OutputConstraint | None:
        """The tightened constraint for an output that starts with `text`; None: nothing to tighten yet."""
        ...

    def violation(self, text: str) -> str | None:
        """Why a complete, schema-valid output breaks the rules (None: it keeps them)."""
        ...


@dataclass(frozen=True)
class ParsedOutput:
    """A validated output: the reasoning text (mode b; "" otherwise) and the JSON value."""

    reasoning: str
    value: Any


@dataclass(frozen=True)
class OutputConstraint:
    """A JSON Schema the output must satisfy, kept as canonical text so the constraint is hashable.

    Build it with `OutputConstraint.from_schema`; each backend compiles it its own way (llguidance for
    the local backends, a server dialect over HTTP), and every completion is validated against it again.
    `OutputConstraint.from_lark` makes the other kind: the whole output is text in a Lark grammar (a
    program), enforced by llguidance only; no server dialect carries it, and its reader judges the text.
    """

    schema_json: str
    reasoning: ReasoningPrefix | None = None
    name: str = "output"
    staging: Staging | None = None
    grammar: str | None = None  # a whole-output Lark grammar (llguidance's dialect) instead of the schema

    @classmethod
    def from_lark(cls, grammar: str, *, name: str = "output") -> OutputConstraint:
        """A constraint that the output is text in `grammar`, a Lark grammar with a `start` rule."""
        if not grammar.strip():
            raise ConstraintError(f"The grammar of the output constraint '{name}' is empty.")
        return cls("{}", None, name, None, grammar)

    @classmethod
    def from_schema(cls, schema: Mapping[str, Any], *, reasoning: ReasoningPrefix | None = None,
                    name: str = "output", staging: Staging | None = None) -> OutputConstraint:
        """Check `schema` against the JSON Schema meta-schema and wrap it; a malformed one raises."""
        # Key order is kept: grammar engines emit properties in schema order (reasoning first, then plan).
        schema_json = json.dumps(dict(schema), separators=(",", ":"), ensure_ascii=False)
        problem = schema_problem(schema_json)
        if problem is not None:
            raise ConstraintError(f"The output schema '{name}' is not a valid JSON Schema: {problem}.")
        return cls(schema_json, reasoning, name, staging)

    @cached_property
    def schema(self) -> dict[str, Any]:
        """The schema as a dict (parsed once)."""
        value: dict[str, Any] = json.loads(self.schema_json)
        return value

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form, for cache keys and records."""
        if self.grammar is not None:  # the grammar can be large: its hash tells constraints apart
            from nlap_local.core.hashing import sha256_text

            return {"name": self.name, "grammar_sha256": sha256_text(self.grammar)}
        reasoning = None
        if self.reasoning:
            reasoning = {"delimiter": self.reasoning.delimiter, "max_chars": self.reasoning.max_chars}
        out = {"name": self.name, "schema": self.schema, "reasoning": reasoning}
        if self.staging is not None:  # the rules are part of the request: a replay cache must tell them apart
            out["staging"] = repr(self.staging)
        return out

    def grammar_schema(self) -> dict[str, Any]:
        """The schema as handed to llguidance: one-line JSON with Python's separators, no free whitespace.

        llguidance otherwise lets the model pad JSON with newlines and spaces, which small models do at
        length, spending tokens and sometimes never closing. The validation schema is left untouched.
        """
        return {"x-guidance": {"whitespace_flexible": False, "item_separator": ", ", "key_separator": ": "},
                **self.schema}

    def lark_grammar(self) -> str:
        """The llguidance Lark grammar: `%json` alone, or a free segment ended by its `suffix`, then `%json`
        (or the constraint's own grammar)."""
        if self.grammar is not None:
            return self.grammar
        body = json.dumps(self.grammar_schema(), separators=(",", ":"), ensure_ascii=False)
        if self.reasoning is None:
            return f"start: plan\nplan: %json {body}\n"
        r = self.reasoning
        return (f"start: reasoning plan\n"
                f"reasoning[suffix={json.dumps(r.delimiter)}]: /(.|\\n){{0,{r.max_chars}}}/\n"
                f"plan: %json {body}\n")

    def parse(self, text: str) -> ParsedOutput:
        """Split off the reasoning, decode the JSON and validate it; raises OutputValidationError. Under a
        grammar the value is the text itself (what it means is for its reader to judge)."""
        if self.grammar is not None:
            return ParsedOutput("", text)
        reasoning, body = "", text
        if self.reasoning is not None:
            cut = text.find(self.reasoning.delimiter)
            if cut < 0:
                raise OutputValidationError("no_delimiter", f"The output has no delimiter {self.reasoning.delimiter!r} "
                                            "between reasoning and JSON.")
            reasoning, body = text[:cut], text[cut + len(self.reasoning.delimiter):]
        try:
            value = json.loads(body, parse_constant=_reject_constant)
        except json.JSONDecodeError as exc:
            raise OutputValidationError("invalid_json", f"The output is not valid JSON: {exc.msg} at char {exc.pos}.") \
                from exc
        except (ValueError, RecursionError) as exc:  # NaN/Infinity, a 5000-digit integer, absurd nesting
            raise OutputValidationError("invalid_json", f"The output is not usable JSON: {str(exc)[:160]}.") from exc
        self.validate_value(value)
        problem = self.staging.violation(text) if self.staging is not None else None
        if problem:
            raise OutputValidationError("rules", f"The output breaks the plan's rules: {problem}.")
        return ParsedOutput(reasoning, value)

    def validate_value(self, value: Any) -> None:
        """Check a decoded value against the schema; the first (best) error is reported."""
        from jsonschema import Draft202012Validator
        from jsonschema.exceptions import best_match

        error = best_match(Draft202012Validator(self.schema).iter_errors(value))
        if error is not None:
            where = "/".join(str(p) for p in error.absolute_path) or "the top"
            raise OutputValidationError("schema", f"The output does not match the schema at {where}: {error.message}.")

    def check(self, text: str) -> tuple[ParsedOutput | None, OutputValidationError | None]:
        """`parse`, returning the error instead of raising (backends attach it to the completion)."""
        try:
            return self.parse(text), None
        except OutputValidationError as exc:
            return None, exc


def _reject_constant(name: str) -> Any:
    """NaN and Infinity are not JSON; Python's decoder accepts them unless told otherwise."""
    raise ValueError(f"{name} is not a JSON number")


def with_reasoning_field(schema: Mapping[str, Any], *, max_steps: int = 8, max_step_chars: int = 160,
                         field: str = "reasoning") -> dict[str, Any]:
    """Mode a: a copy of an object schema with a required, length-bounded list of steps as its FIRST field."""
    if schema.get("type") != "object":
        raise ConstraintError("A reasoning field can only be added to a schema of type 'object'.")
    properties = dict(schema.get("properties", {}))
    if field in properties:
        raise ConstraintError(f"The schema already has a property named {field!r}.")
    steps = {"type": "array", "items": {"type": "string", "minLength": 1, "maxLength": max_step_chars},
             "minItems": 1, "maxItems": max_steps}
    required = [field, *[r for r in schema.get("required", []) if r != field]]
    return {**schema, "properties": {field: steps, **properties}, "required": required}
