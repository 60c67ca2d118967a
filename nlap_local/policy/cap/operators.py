"""What Python's operators do to program values, each bounded before it runs."""

from __future__ import annotations

import ast
import operator
from collections.abc import Callable
from typing import Any

from nlap_local.policy.cap.outcome import Halt
from nlap_local.policy.cap.text import Text
from nlap_local.policy.cap.values import DEEP, INTS, NUMBERS, SEQUENCES, ObjectView, type_name

_ARITHMETIC: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
    ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod, ast.Pow: operator.pow, ast.LShift: operator.lshift,
    ast.RShift: operator.rshift, ast.BitOr: operator.or_, ast.BitXor: operator.xor, ast.BitAnd: operator.and_,
}
_SYMBOLS: dict[type, str] = {
    ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//", ast.Mod: "%", ast.Pow: "**",
    ast.LShift: "<<", ast.RShift: ">>", ast.BitOr: "|", ast.BitXor: "^", ast.BitAnd: "&",
}
_ORDERINGS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt,
    ast.GtE: operator.ge,
}


class Operators(Text):
    """Arithmetic, comparison, membership and indexing of values already evaluated."""

    def _hashable(self, key: Any) -> None:
        if type(key) is tuple or type(key) is ObjectView:
            self._measure(key)

    def _binop(self, op: ast.operator, left: Any, right: Any) -> Any:
        kind, left_kind, right_kind = type(op), type(left), type(right)
        if left_kind in NUMBERS and right_kind in NUMBERS:
            if kind is ast.Pow:
                self._check_power(left, right)
            elif kind is ast.LShift:
                self._check_shift(left, right)
            return self._int(_ARITHMETIC[kind](left, right))
        if kind is ast.Add and left_kind is right_kind and left_kind in SEQUENCES:
            self._length(len(left) + len(right))
            return self._new(left + right)
        if kind is ast.Mult:
            if left_kind in SEQUENCES and right_kind in INTS:
                return self._repeat(left, right)
            if right_kind in SEQUENCES and left_kind in INTS:
                return self._repeat(right, left)
        if kind is ast.Mod and left_kind is str:
            raise Halt("unsupported", "string formatting with % is not in the subset")
        names = f"'{left_kind.__name__}' and '{right_kind.__name__}'"
        raise TypeError(f"unsupported operand type(s) for {_SYMBOLS[kind]}: {names}")

    def _check_power(self, base: Any, exponent: Any) -> None:
        if type(base) not in INTS or type(exponent) not in INTS or exponent <= 0 or abs(base) <= 1:
            return
        # the result has more than (bits(base) - 1) * exponent bits: refuse before computing it
        if (abs(base).bit_length() - 1) * exponent >= self.limits.max_int_bits:
            raise Halt("limit_int", f"an integer over {self.limits.max_int_bits} bits")

    def _check_shift(self, value: Any, shift: Any) -> None:
        if type(value) not in INTS or type(shift) not in INTS or value == 0 or shift <= 0:
            return
        if abs(value).bit_length() + shift > self.limits.max_int_bits:
            raise Halt("limit_int", f"an integer over {self.limits.max_int_bits} bits")

    def _repeat(self, sequence: Any, count: int) -> Any:
        if count <= 0 or not sequence:
            return self._new(sequence[:0])
        self._length(len(sequence) * count)
        return self._new(sequence * count)

    def _truth(self, value: Any) -> bool:
        return bool(value)

    def _compare(self, op: ast.cmpop, left: Any, right: Any) -> bool:
        kind = type(op)
        if kind is ast.Is:
            return left is right
        if kind is ast.IsNot:
            return left is not right
        if kind is ast.In:
            return self._contains(right, left)
        if kind is ast.NotIn:
            return not self._contains(right, left)
        if type(left) in DEEP or type(right) in DEEP:
            self._measure(left, right)
        return bool(_ORDERINGS[kind](left, right))

    def _contains(self, container: Any, item: Any) -> bool:
        kind = type(container)
        if kind is str:
            if type(item) is not str:
                raise TypeError(f"'in <string>' requires string as left operand, not {type_name(item)}")
            return item in container
        if kind is list or kind is tuple:
            self._measure(container, item)
            return item in container
        if kind is dict:
            self._hashable(item)
            return item in container
        if kind is range:
            # Python scans a range element by element for anything but an int: answer without the scan
            if type(item) in INTS:
                return item in container
            if type(item) is float:
                return item.is_integer() and int(item) in container
            return False
        raise TypeError(f"argument of type '{kind.__name__}' is not iterable")

    def _item(self, container: Any, key: Any) -> Any:
        kind = type(container)
        if kind in (list, tuple, str, range):
            if type(key) is slice:
                result = container[key]
                return result if kind is range else self._new(result)
            if type(key) not in INTS:
                raise TypeError(f"{kind.__name__} indices must be integers or slices, not {type_name(key)}")
            return container[key]
        if kind is dict:
            self._hashable(key)
            if key not in container:
                raise Halt("runtime", f"KeyError: {self._short(key)}")
            return container[key]
        raise TypeError(f"'{kind.__name__}' object is not subscriptable")
