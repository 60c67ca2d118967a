"""What a run may spend: its counters, the deadline, the allocation estimate and bounded walks over values."""

from __future__ import annotations

import time
from typing import Any

from nlap_local.policy.cap.limits import Limits
from nlap_local.policy.cap.outcome import Halt
from nlap_local.policy.cap.values import ATOMS, DEEP, ObjectView, estimated_bytes


class Budget:
    """The counters and bounds of one run: every layer of the interpreter charges what it does here."""

    def __init__(self, limits: Limits, deadline: float) -> None:
        self.limits = limits
        self.deadline = deadline
        self.statements = 0
        self.iterations = 0
        self.actions = 0
        self.allocated = 0
        self.nodes = 0

    def _next_statement(self) -> None:
        if self.statements >= self.limits.max_statements:
            raise Halt("limit_statements", f"ran more than {self.limits.max_statements} statements")
        self.statements += 1
        self._tick()

    def _next_iteration(self) -> None:
        if self.iterations >= self.limits.max_iterations:
            raise Halt("limit_iterations", f"ran more than {self.limits.max_iterations} loop iterations")
        self.iterations += 1
        self._tick()

    def _next_action(self) -> None:
        if self.actions >= self.limits.max_actions:
            raise Halt("limit_actions", f"more than {self.limits.max_actions} actions")
        self.actions += 1

    def _tick(self) -> None:
        if time.perf_counter() > self.deadline:
            raise Halt("limit_time", f"ran past {self.limits.wall_seconds} s")

    def _charge(self, cost: int) -> None:
        self.allocated += cost
        if self.allocated > self.limits.max_alloc_bytes:
            raise Halt("limit_memory", f"allocated more than {self.limits.max_alloc_bytes} bytes (estimated)")

    def _length(self, length: int) -> None:
        if length > self.limits.max_sequence:
            raise Halt("limit_sequence", f"a sequence of {length} items, over {self.limits.max_sequence}")

    def _new(self, value: Any) -> Any:
        self._length(len(value))
        self._charge(estimated_bytes(value))
        return value

    def _int(self, value: Any) -> Any:
        kind = type(value)
        if kind is int:
            if value.bit_length() > self.limits.max_int_bits:
                raise Halt("limit_int", f"an integer over {self.limits.max_int_bits} bits")
        elif kind is complex:
            raise ValueError("math domain error (complex result)")
        return value

    def _count(self, parts: int) -> None:
        self.nodes += parts
        if self.nodes > self.limits.max_value_nodes:
            raise Halt("limit_sequence", f"a value of more than {self.limits.max_value_nodes} parts")

    def _enter(self, depth: int) -> None:
        if depth >= self.limits.max_depth:
            raise Halt("limit_depth", f"a value nested deeper than {self.limits.max_depth} (or a cycle)")
        self._tick()

    def _measure(self, *values: Any) -> None:
        """Bound what Python's own deep operations (==, <, hash, sort) will walk, before they run."""
        self.nodes = 0
        for value in values:
            if type(value) in DEEP:
                self._count(1)
                self._walk(value, 0)

    def _walk(self, value: Any, depth: int) -> None:
        self._enter(depth)
        kind = type(value)
        if kind is dict:
            self._count(2 * len(value))
            for key, item in value.items():
                if type(key) in DEEP:
                    self._walk(key, depth + 1)
                if type(item) in DEEP:
                    self._walk(item, depth + 1)
        else:
            items = value._fields.values() if kind is ObjectView else value
            self._count(len(items))
            if DEEP.isdisjoint(map(type, items)):  # a flat sequence, checked at C speed
                return
            for item in items:
                if type(item) in DEEP:
                    self._walk(item, depth + 1)

    def _bound_numbers(self, value: Any, depth: int) -> None:
        """Holds every number in a value (measured first) to the bounds of the numbers a program computes."""
        kind = type(value)
        if kind not in DEEP:
            self._int(value)
            return
        self._enter(depth)
        if kind is dict:
            items: Any = [*value, *value.values()]
        else:
            items = value._fields.values() if kind is ObjectView else value
        for item in items:
            if type(item) is int:
                self._int(item)
            elif type(item) in DEEP:
                self._bound_numbers(item, depth + 1)

    def _export(self, value: Any) -> Any:
        """A bounded deep copy of a program value for our own code (ranges become lists)."""
        self.nodes = 0
        self._count(1)
        return self._copy(value, 0)

    def _copy(self, value: Any, depth: int) -> Any:
        kind = type(value)
        if kind in ATOMS:
            return value
        self._enter(depth)
        result: Any
        if kind is list or kind is tuple:
            self._count(len(value))
            if ATOMS.issuperset(map(type, value)):
                result = list(value) if kind is list else value
            else:
                items = [item if type(item) in ATOMS else self._copy(item, depth + 1) for item in value]
                result = items if kind is list else tuple(items)
        elif kind is dict:
            self._count(2 * len(value))
            result = {
                key if type(key) in ATOMS else self._copy(key, depth + 1): (
                    item if type(item) in ATOMS else self._copy(item, depth + 1)
                )
                for key, item in value.items()
            }
        elif kind is range:
            self._length(len(value))
            self._count(len(value))
            result = list(value)
        else:
            raise Halt("internal", f"sandbox bug: a {kind.__name__} value inside the program")
        self._charge(estimated_bytes(result))
        return result
