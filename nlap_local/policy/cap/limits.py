"""Hard bounds on one sandboxed run of a model-written program."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """Hard bounds on one run. max_depth bounds the source's statement/expression nesting and, at run time, how
    deep values nest; max_sequence bounds the length of every str, list, tuple, dict a program makes (and of a
    range it materializes); max_value_nodes bounds what a deep operation (==, <, in, hashing a tuple, sorted,
    min, max, passing to an API function) may walk, shared parts counted each time; max_alloc_bytes bounds an
    estimate of all the strings and containers a run creates, never credited back."""

    max_source_bytes: int = 20_000
    max_depth: int = 40
    max_statements: int = 10_000
    max_iterations: int = 5_000
    max_actions: int = 8
    max_sequence: int = 10_000
    max_value_nodes: int = 100_000
    max_int_bits: int = 256
    max_alloc_bytes: int = 32_000_000
    wall_seconds: float = 2.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not value >= 0:
                raise ValueError(f"Limits.{name} must be >= 0, got {value!r}")


DEFAULT_LIMITS = Limits()
