"""Evaluates expression nodes: names, constants, displays, operators, attributes and subscripts."""

from __future__ import annotations

import ast
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from nlap_local.policy.cap.limits import Limits
from nlap_local.policy.cap.operators import Operators
from nlap_local.policy.cap.outcome import Halt
from nlap_local.policy.cap.values import ATOMS, INTS, NUMBERS, ObjectView, plain, type_name

if TYPE_CHECKING:
    from nlap_local.policy.cap.values import Api


class Expressions(Operators):
    """The program's variables and the evaluation of every expression node but calls (calls.py adds them)."""

    def __init__(self, api: Api, limits: Limits, deadline: float) -> None:
        super().__init__(limits, deadline)
        self.env: dict[str, Any] = {name: plain(value) for name, value in api.values.items()}
        self.line: int | None = None
        self.expressions: dict[type, Callable[[Any], Any]] = {
            ast.Name: self._name, ast.Constant: self._constant, ast.List: self._list, ast.Tuple: self._tuple,
            ast.Dict: self._dict, ast.BinOp: self._binop_node, ast.UnaryOp: self._unary, ast.BoolOp: self._boolop,
            ast.Compare: self._compare_node, ast.IfExp: self._ifexp, ast.Attribute: self._attribute,
            ast.Subscript: self._subscript,
        }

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

    def _binop_node(self, node: ast.BinOp) -> Any:
        left = self._eval(node.left)
        return self._binop(node.op, left, self._eval(node.right))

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
