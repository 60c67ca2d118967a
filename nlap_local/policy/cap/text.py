"""Python's repr of a program value, built piece by piece under a length budget."""

from __future__ import annotations

from typing import Any

from nlap_local.policy.cap.budget import Budget
from nlap_local.policy.cap.outcome import Halt
from nlap_local.policy.cap.values import NUMBERS_OR_NONE, ObjectView


class _Full(Exception):
    pass


class Text(Budget):
    """Bounded text of values: str() of a value and the short form error messages quote."""

    def _format(self, value: Any, budget: int) -> str:
        """Python's repr of a value, built piece by piece so that its length is known before it is huge."""
        parts: list[str] = []
        try:
            self._format_into(value, 0, parts, [budget])
        except _Full:
            raise Halt("limit_sequence", f"a string of more than {budget} characters") from None
        return "".join(parts)

    def _short(self, value: Any, budget: int = 60) -> str:
        parts: list[str] = []
        try:
            self._format_into(value, 0, parts, [budget])
        except _Full:
            return "".join(parts)[:budget] + "..."
        return "".join(parts)

    def _format_into(self, value: Any, depth: int, parts: list[str], budget: list[int]) -> None:
        if depth > self.limits.max_depth:
            raise Halt("limit_depth", f"a value nested deeper than {self.limits.max_depth} (or a cycle)")

        def emit(text: str) -> None:
            budget[0] -= len(text)
            parts.append(text)
            if budget[0] < 0:
                raise _Full
            if len(parts) & 1023 == 0:
                self._tick()

        kind = type(value)
        if (kind is list or kind is tuple) and NUMBERS_OR_NONE.issuperset(map(type, value)):
            emit(repr(value))  # numbers print short, so the one repr is bounded too
        elif kind is list or kind is tuple:
            emit("[" if kind is list else "(")
            for index, item in enumerate(value):
                if index:
                    emit(", ")
                self._format_into(item, depth + 1, parts, budget)
            emit("]" if kind is list else ",)" if len(value) == 1 else ")")
        elif kind is dict:
            emit("{")
            for index, (key, item) in enumerate(value.items()):
                if index:
                    emit(", ")
                self._format_into(key, depth + 1, parts, budget)
                emit(": ")
                self._format_into(item, depth + 1, parts, budget)
            emit("}")
        elif kind is ObjectView:
            emit("ObjectView(")
            for index, (name, item) in enumerate(value._fields.items()):
                emit(f"{', ' if index else ''}{name}=")
                self._format_into(item, depth + 1, parts, budget)
            emit(")")
        else:
            emit(repr(value))
