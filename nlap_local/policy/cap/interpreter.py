"""Walks a checked program's AST, with counters, a deadline and copies at the API's boundary."""

from __future__ import annotations

import ast
import operator
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

from nlap_local.policy.cap.limits import Limits
from nlap_local.policy.cap.outcome import safe_str
from nlap_local.policy.cap.values import (
    ATOMS,
    DEEP,
    INTS,
    NUMBERS,
    NUMBERS_OR_NONE,
    SEQUENCES,
    ApiCall,
    ObjectView,
    estimated_bytes,
    plain,
    type_name,
)

if TYPE_CHECKING:
    from nlap_local.policy.cap.values import Api

# Rules a program_error outcome names; "runtime" is an ordinary Python error (ZeroDivisionError, IndexError...).
RUNTIME_RULES = frozenset({
    "runtime", "unsupported", "attribute", "unknown_name", "api_error", "internal",
    "limit_statements", "limit_iterations", "limit_actions", "limit_sequence", "limit_int", "limit_depth",
    "limit_memory", "limit_time",
})

_ROUND_DIGITS = 1000  # round(int, -n) computes 10**n, so n needs a bound even below the int limit


class Halt(Exception):
    def __init__(self, rule: str, message: str) -> None:
        super().__init__(message)
        self.rule, self.message = rule, message


class _Full(Exception):
    pass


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
_BREAK, _CONTINUE = 1, 2


# ------------------------------------------------------------------------------------------------ interpreter


class Interpreter:
    def __init__(self, api: Api, limits: Limits, deadline: float) -> None:
        self.api = api
        self.limits = limits
        self.deadline = deadline
        self.env: dict[str, Any] = {name: plain(value) for name, value in api.values.items()}
        self.calls: list[ApiCall] = []
        self.statements = 0
        self.iterations = 0
        self.actions = 0
        self.allocated = 0
        self.nodes = 0
        self.line: int | None = None
        self.expressions: dict[type, Callable[[Any], Any]] = {
            ast.Name: self._name, ast.Constant: self._constant, ast.List: self._list, ast.Tuple: self._tuple,
            ast.Dict: self._dict, ast.BinOp: self._binop_node, ast.UnaryOp: self._unary, ast.BoolOp: self._boolop,
            ast.Compare: self._compare_node, ast.IfExp: self._ifexp, ast.Call: self._call,
            ast.Attribute: self._attribute, ast.Subscript: self._subscript,
        }
        self.builtins: dict[str, Callable[[list[Any], dict[str, Any]], Any]] = {
            "len": self._b_len, "range": self._b_range, "min": self._b_min, "max": self._b_max, "abs": self._b_abs,
            "round": self._b_round, "sorted": self._b_sorted, "sum": self._b_sum, "enumerate": self._b_enumerate,
            "zip": self._b_zip, "list": self._b_list, "int": self._b_int, "float": self._b_float, "str": self._b_str,
            "bool": self._b_bool,
        }

    def run(self, tree: ast.Module) -> None:
        self._tick()
        self._block(tree.body)

    # -- budgets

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

    # -- statements

    def _block(self, body: list[ast.stmt]) -> int:
        for statement in body:
            signal = self._statement(statement)
            if signal:
                return signal
        return 0

    def _statement(self, node: ast.stmt) -> int:
        self.line = node.lineno
        if self.statements >= self.limits.max_statements:
            raise Halt("limit_statements", f"ran more than {self.limits.max_statements} statements")
        self.statements += 1
        self._tick()
        if isinstance(node, ast.Expr):
            self._eval(node.value)
        elif isinstance(node, ast.Assign):
            value = self._eval(node.value)
            for target in node.targets:
                self._assign(target, value)
        elif isinstance(node, ast.AugAssign):
            self._augassign(node)
        elif isinstance(node, ast.If):
            return self._block(node.body if self._truth(self._eval(node.test)) else node.orelse)
        elif isinstance(node, ast.For):
            self._for(node)
        elif isinstance(node, ast.Break):
            return _BREAK
        elif isinstance(node, ast.Continue):
            return _CONTINUE
        elif not isinstance(node, ast.Pass):
            raise Halt("internal", f"sandbox bug: unchecked statement {type(node).__name__}")
        return 0

    def _for(self, node: ast.For) -> None:
        iterable = self._eval(node.iter)
        for item in self._items(iterable):
            self.line = node.lineno
            if self.iterations >= self.limits.max_iterations:
                raise Halt("limit_iterations", f"ran more than {self.limits.max_iterations} loop iterations")
            self.iterations += 1
            self._tick()
            self._assign(node.target, item)
            if self._block(node.body) == _BREAK:
                break

    def _items(self, value: Any) -> Iterator[Any]:
        kind = type(value)
        if kind is list:
            # by index, like Python's own list iterator: no snapshot to copy, and the list cannot grow in place
            index = 0
            while index < len(value):
                yield value[index]
                index += 1
        elif kind in (tuple, str, range):
            yield from value
        elif kind is dict:
            keys = iter(value)
            while True:
                try:
                    key = next(keys)
                except StopIteration:
                    return
                except RuntimeError as exc:
                    raise Halt("runtime", f"RuntimeError: {exc}") from None
                yield key
        else:
            raise TypeError(f"'{type_name(value)}' object is not iterable")

    def _assign(self, target: ast.expr, value: Any) -> None:
        if isinstance(target, ast.Name):
            self.env[target.id] = value
        elif isinstance(target, ast.Tuple):
            for element, item in zip(target.elts, self._unpack(value, len(target.elts)), strict=True):
                self._assign(element, item)
        elif isinstance(target, ast.Subscript):
            container = self._eval(target.value)
            key = self._eval(target.slice)
            self._store(container, key, value)
        else:
            raise Halt("internal", f"sandbox bug: unchecked target {type(target).__name__}")

    def _unpack(self, value: Any, count: int) -> list[Any]:
        if type(value) not in (list, tuple, str, range, dict):
            raise TypeError(f"cannot unpack non-iterable {type_name(value)} object")
        length = len(value)
        if length > count:
            raise ValueError(f"too many values to unpack (expected {count})")
        if length < count:
            raise ValueError(f"not enough values to unpack (expected {count}, got {length})")
        return list(value)

    def _store(self, container: Any, key: Any, value: Any) -> None:
        kind = type(container)
        if kind is list:
            if type(key) not in INTS:
                raise TypeError(f"list indices must be integers, not {type_name(key)}")
            container[key] = value
        elif kind is dict:
            self._hashable(key)
            if key not in container:
                self._length(len(container) + 1)
                self._charge(100)
            container[key] = value
        else:
            raise TypeError(f"'{type_name(container)}' object does not support item assignment")

    def _augassign(self, node: ast.AugAssign) -> None:
        target = node.target
        if isinstance(target, ast.Name):
            current = self._lookup(target.id)
            self.env[target.id] = self._binop(node.op, current, self._eval(node.value))
        elif isinstance(target, ast.Subscript):
            container = self._eval(target.value)
            key = self._eval(target.slice)
            current = self._item(container, key)
            self._store(container, key, self._binop(node.op, current, self._eval(node.value)))
        else:
            raise Halt("internal", f"sandbox bug: unchecked target {type(target).__name__}")

    # -- expressions

    def _eval(self, node: ast.expr) -> Any:
        self.line = node.lineno
        self._tick()
        return self.expressions[type(node)](node)

    def _lookup(self, name: str) -> Any:
        try:
            return self.env[name]
        except KeyError:
            raise Halt("unknown_name", f"name {name!r} is not defined here") from None

    def _name(self, node: ast.Name) -> Any:
        return self._lookup(node.id)

    def _constant(self, node: ast.Constant) -> Any:
        return node.value

    def _list(self, node: ast.List) -> Any:
        return self._new([self._eval(element) for element in node.elts])

    def _tuple(self, node: ast.Tuple) -> Any:
        return self._new(tuple(self._eval(element) for element in node.elts))

    def _dict(self, node: ast.Dict) -> Any:
        result: dict[Any, Any] = {}
        for key_node, value_node in zip(node.keys, node.values, strict=True):
            assert key_node is not None  # the checker refuses `**` in dict displays
            key = self._eval(key_node)
            value = self._eval(value_node)
            self._hashable(key)
            result[key] = value
        return self._new(result)

    def _hashable(self, key: Any) -> None:
        if type(key) is tuple or type(key) is ObjectView:
            self._measure(key)

    def _binop_node(self, node: ast.BinOp) -> Any:
        left = self._eval(node.left)
        return self._binop(node.op, left, self._eval(node.right))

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

    def _unary(self, node: ast.UnaryOp) -> Any:
        operand = self._eval(node.operand)
        kind = type(node.op)
        if kind is ast.Not:
            return not self._truth(operand)
        if type(operand) not in NUMBERS or (kind is ast.Invert and type(operand) is float):
            symbol = {ast.USub: "-", ast.UAdd: "+", ast.Invert: "~"}[kind]
            raise TypeError(f"bad operand type for unary {symbol}: '{type_name(operand)}'")
        if kind is ast.USub:
            return -operand
        if kind is ast.UAdd:
            return +operand
        return ~operand

    def _truth(self, value: Any) -> bool:
        return bool(value)

    def _boolop(self, node: ast.BoolOp) -> Any:
        is_and = type(node.op) is ast.And
        value: Any = None
        for value_node in node.values:
            value = self._eval(value_node)
            if self._truth(value) != is_and:
                return value
        return value

    def _compare_node(self, node: ast.Compare) -> Any:
        left = self._eval(node.left)
        for op, comparator in zip(node.ops, node.comparators, strict=True):
            right = self._eval(comparator)
            if not self._compare(op, left, right):
                return False
            left = right
        return True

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

    def _ifexp(self, node: ast.IfExp) -> Any:
        return self._eval(node.body) if self._truth(self._eval(node.test)) else self._eval(node.orelse)

    def _attribute(self, node: ast.Attribute) -> Any:
        value = self._eval(node.value)
        if type(value) is not ObjectView:
            message = f"cannot read .{node.attr} of a {type_name(value)}: only described objects have attributes"
            raise Halt("attribute", message)
        fields = value._fields
        if node.attr not in fields:
            known = ", ".join(fields)
            raise Halt("attribute", f"an object has no field {node.attr!r} (fields: {known})")
        result = fields[node.attr]
        if type(result) in ATOMS:
            return result
        copied = plain(result)
        self._measure(copied)
        self._charge(40 * self.nodes)
        return copied

    def _subscript(self, node: ast.Subscript) -> Any:
        container = self._eval(node.value)
        index = node.slice
        if isinstance(index, ast.Slice):
            parts = [None if part is None else self._eval(part) for part in (index.lower, index.upper, index.step)]
            for part in parts:
                if part is not None and type(part) not in INTS:
                    raise TypeError("slice indices must be integers or None")
            return self._item(container, slice(*parts))
        return self._item(container, self._eval(index))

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
            if self.actions >= self.limits.max_actions:
                raise Halt("limit_actions", f"more than {self.limits.max_actions} actions")
            self.actions += 1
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
        return returned

    # -- builtins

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
        result = self._new(list(zip(*sequences, strict=False)))
        self._charge(estimated_bytes(tuple(sequences)) * len(result))
        return result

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

    # -- text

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
