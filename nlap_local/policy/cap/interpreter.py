"""Runs a checked program's statements and control flow, on the layers below (calls, expressions, budget)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from typing import Any

from nlap_local.policy.cap.calls import Calls
from nlap_local.policy.cap.outcome import Halt
from nlap_local.policy.cap.values import INTS, type_name

_BREAK, _CONTINUE = 1, 2


class Interpreter(Calls):
    """Walks a checked program's AST, with counters, a deadline and copies at the API's boundary.

    Each layer is a module: budget.py (what a run may spend), text.py (bounded repr), operators.py,
    expressions.py, calls.py (API functions and builtins) and, here, statements."""

    def run(self, tree: ast.Module) -> None:
        self._tick()
        self._block(tree.body)

    def _block(self, body: list[ast.stmt]) -> int:
        for statement in body:
            signal = self._statement(statement)
            if signal:
                return signal
        return 0

    def _statement(self, node: ast.stmt) -> int:
        self.line = node.lineno
        self._next_statement()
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
            self._next_iteration()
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
