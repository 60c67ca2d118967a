"""Calls: the API's functions (copied across the boundary, their results checked) and the subset's builtins."""

from __future__ import annotations

import ast
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from nlap_local.policy.cap.expressions import Expressions
from nlap_local.policy.cap.limits import Limits
from nlap_local.policy.cap.outcome import Halt, safe_str
from nlap_local.policy.cap.values import (
    DEEP,
    INTS,
    NUMBERS,
    SEQUENCES,
    ApiCall,
    estimated_bytes,
    plain,
    sequence_bytes,
    type_name,
)

if TYPE_CHECKING:
    from nlap_local.policy.cap.values import Api

_ROUND_DIGITS = 1000  # round(int, -n) computes 10**n, so n needs a bound even below the int limit


class Calls(Expressions):
    """Call nodes: API functions by name (the calls recorded), else the builtins below."""

    def __init__(self, api: Api, limits: Limits, deadline: float) -> None:
        super().__init__(api, limits, deadline)
        self.api = api
        self.calls: list[ApiCall] = []
        self.expressions[ast.Call] = self._call
        self.builtins: dict[str, Callable[[list[Any], dict[str, Any]], Any]] = {
            "len": self._b_len, "range": self._b_range, "min": self._b_min, "max": self._b_max, "abs": self._b_abs,
            "round": self._b_round, "sorted": self._b_sorted, "sum": self._b_sum, "enumerate": self._b_enumerate,
            "zip": self._b_zip, "list": self._b_list, "int": self._b_int, "float": self._b_float, "str": self._b_str,
            "bool": self._b_bool,
        }

    def _call(self, node: ast.Call) -> Any:
        assert isinstance(node.func, ast.Name)  # the checker allows calls by name only
        name = node.func.id
        args = [self._eval(arg) for arg in node.args]
        kwargs = {kw.arg: self._eval(kw.value) for kw in node.keywords if kw.arg is not None}
        self.line = node.lineno
        self._tick()
        if name in self.api.functions:
            return self._call_api(name, args, kwargs, node.lineno)
        return self.builtins[name](args, kwargs)

    def _call_api(self, name: str, args: list[Any], kwargs: dict[str, Any], line: int) -> Any:
        action = name in self.api.actions
        if action:
            self._next_action()
        passed = [self._export(arg) for arg in args]
        passed_kw = {key: self._export(value) for key, value in kwargs.items()}
        recorded = ApiCall(name, tuple(self._export(arg) for arg in args),
                           {key: self._export(value) for key, value in kwargs.items()}, line, action)
        try:
            result = self.api.functions[name](*passed, **passed_kw)
        except Exception as exc:
            raise Halt("api_error", f"{name}(): {type(exc).__name__}: {safe_str(exc)}") from None
        self.calls.append(recorded)
        self._tick()
        try:
            returned = plain(result, self.limits.max_depth)
        except (TypeError, ValueError) as exc:
            raise Halt("internal", f"API function {name} returned {exc}") from None
        self._measure(returned)
        self._charge(40 * self.nodes)
        self._bound_numbers(returned, 0)
        return returned

    def _sequence(self, value: Any) -> Any:
        """Something Python's builtins may iterate in one go: its length is checked first."""
        kind = type(value)
        if kind in SEQUENCES:
            return value
        if kind is range:
            self._length(len(value))
            return value
        if kind is dict:
            return list(value)
        raise TypeError(f"'{kind.__name__}' object is not iterable")

    def _b_len(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        value = args[0]
        if type(value) not in (str, list, tuple, dict, range):
            raise TypeError(f"object of type '{type_name(value)}' has no len()")
        return len(value)

    def _b_range(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        for arg in args:
            if type(arg) not in INTS:
                raise TypeError(f"'{type_name(arg)}' object cannot be interpreted as an integer")
        return range(*args)

    def _extreme(self, args: list[Any], pick: Callable[[Any], Any], name: str) -> Any:
        items = self._sequence(args[0]) if len(args) == 1 else args
        self._measure(items if type(items) in DEEP else ())
        if not items:
            raise ValueError(f"{name}() arg is an empty sequence")
        return pick(items)

    def _b_min(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._extreme(args, min, "min")

    def _b_max(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._extreme(args, max, "max")

    def _b_abs(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if type(args[0]) not in NUMBERS:
            raise TypeError(f"bad operand type for abs(): '{type_name(args[0])}'")
        return abs(args[0])

    def _b_round(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        value = args[0]
        digits = args[1] if len(args) > 1 else None
        if type(value) not in NUMBERS:
            raise TypeError(f"type {type_name(value)} doesn't define __round__ method")
        if digits is None:
            return self._int(round(value))
        if type(digits) not in INTS:
            raise TypeError(f"'{type_name(digits)}' object cannot be interpreted as an integer")
        if abs(digits) > _ROUND_DIGITS:
            raise Halt("limit_int", f"round() to more than {_ROUND_DIGITS} digits")
        return self._int(round(value, digits))

    def _b_sorted(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        items = self._sequence(args[0])
        reverse = kwargs.get("reverse", False)
        if type(reverse) not in INTS:
            raise TypeError(f"'{type_name(reverse)}' object cannot be interpreted as an integer")
        self._measure(items)
        return self._new(sorted(items, reverse=bool(reverse)))

    def _b_sum(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        items = self._sequence(args[0])
        start = args[1] if len(args) > 1 else 0
        if type(start) not in NUMBERS or any(type(item) not in NUMBERS for item in items):
            raise Halt("unsupported", "sum() adds numbers only in the subset")
        return self._int(sum(items, start))

    def _b_enumerate(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        items = self._sequence(args[0])
        start = args[1] if len(args) > 1 else 0
        if type(start) not in INTS:
            raise TypeError(f"'{type_name(start)}' object cannot be interpreted as an integer")
        self._int(start + len(items))
        result = self._new(list(enumerate(items, start)))
        self._charge(estimated_bytes((0, 0)) * len(result))
        return result

    def _b_zip(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        sequences = [self._sequence(arg) for arg in args]
        length = min(map(len, sequences))
        # charged before it is built: a list of `length` tuples, each holding one item of every sequence
        self._length(length)
        self._charge(sequence_bytes(length) + sequence_bytes(len(sequences)) * length)
        return list(zip(*sequences, strict=False))

    def _b_list(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._new(list(self._sequence(args[0]))) if args else self._new([])

    def _b_int(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if not args:
            return 0
        value = args[0]
        if len(args) == 2:
            if type(value) is not str or type(args[1]) not in INTS:
                raise TypeError("int() can't convert non-string with explicit base")
            return self._int(int(value, args[1]))
        if type(value) not in (*NUMBERS, str):
            raise TypeError(f"int() argument must be a string or a real number, not '{type_name(value)}'")
        return self._int(int(value))

    def _b_float(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if not args:
            return 0.0
        if type(args[0]) not in (*NUMBERS, str):
            raise TypeError(f"float() argument must be a string or a real number, not '{type_name(args[0])}'")
        return float(args[0])

    def _b_str(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if not args:
            return ""
        if type(args[0]) is str:
            return args[0]
        return self._new(self._format(args[0], self.limits.max_sequence))

    def _b_bool(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._truth(args[0]) if args else False
