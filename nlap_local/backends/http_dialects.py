"""How each OpenAI-compatible server takes an output constraint: the per-server "constraint dialect"."""

from __future__ import annotations

from typing import Any, cast

from nlap_local.backends.capabilities import CONSTRAINT_MODES, ConstraintMode
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.errors import ConstraintError

DIALECTS = {
    "json_schema": "response_format {type: json_schema} (OpenAI, vLLM, Ollama, llama.cpp's C++ server)",
    "json_object": "response_format {type: json_object, schema} (llama-cpp-python's server, which answers 500 "
                   "to json_schema; its converter drops integer bounds, so validation catches those)",
    "gbnf": "a GBNF `grammar` field built here, integer bounds included (llama.cpp servers); the only dialect "
            "for free-text reasoning",
    "none": "no constraint sent; the reply is still validated",
}
# llama.cpp-family servers accept these sampler fields; hosted OpenAI-style APIs may reject them.
LLAMA_FAMILY = ("json_object", "gbnf")


def check_dialect(dialect: str) -> str:
    """`dialect`, or an error listing the known ones."""
    if dialect not in DIALECTS:
        from nlap_local.core.registry import unknown_name

        raise unknown_name("constraint dialect", dialect, DIALECTS)
    return dialect


def constraint_mode(dialect: str) -> ConstraintMode:
    """The capability a dialect gives: each dialect is also the name of its constraint mode."""
    if check_dialect(dialect) not in CONSTRAINT_MODES:
        raise AssertionError(f"dialect {dialect!r} has no constraint mode in capabilities.CONSTRAINT_MODES")
    return cast(ConstraintMode, dialect)


def constraint_fields(dialect: str, constraint: OutputConstraint | None) -> dict[str, Any]:
    """The request-body fields that carry `constraint` in `dialect`; one it cannot express raises. A grammar
    constraint (a program) is sent as nothing in every dialect: the caller records it as not enforced."""
    if constraint is None or dialect == "none" or constraint.grammar is not None:
        return {}
    if constraint.reasoning is not None and dialect != "gbnf":
        raise ConstraintError(f"The '{dialect}' dialect cannot express free-text reasoning before the JSON.",
                              hint="Use the 'gbnf' dialect, or put the reasoning in a JSON field (mode a).")
    if dialect == "json_schema":
        return {"response_format": {"type": "json_schema",
                                    "json_schema": {"name": constraint.name, "schema": constraint.schema, "strict": True}}}
    if dialect == "json_object":
        return {"response_format": {"type": "json_object", "schema": constraint.schema}}
    return {"grammar": to_gbnf(constraint)}


def to_gbnf(constraint: OutputConstraint) -> str:
    """A GBNF grammar for the constraint, converted here so that a failure raises instead of loosening."""
    from nlap_local.backends.gbnf import literal, schema_to_gbnf

    if constraint.reasoning is None:
        return schema_to_gbnf(constraint.schema)
    r = constraint.reasoning
    # GBNF has no "text not containing X": the reasoning excludes the delimiter's first character.
    return (f"root ::= reasoning {literal(r.delimiter)} plan\n"
            f"reasoning ::= [^{_gbnf_class_char(r.delimiter[0])}]{{0,{r.max_chars}}}\n"
            + schema_to_gbnf(constraint.schema, root="plan"))


def _gbnf_class_char(char: str) -> str:
    return {"\n": "\\n", "\t": "\\t", "]": "\\]", "\\": "\\\\", "^": "\\^", "-": "\\-"}.get(char, char)
