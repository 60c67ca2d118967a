"""The Python subset a program may use: its builtins, the rules a refusal names, and the static check before a run."""

from __future__ import annotations

import ast
import inspect
import warnings
from collections.abc import Callable, Collection, Mapping
from typing import Any

from nlap_local.policy.cap.limits import Limits

# Rules a program_rejected outcome names; found before anything runs. Node types outside the subset are
# named "not_allowed:<what>" (NOT_ALLOWED_PREFIX), e.g. "not_allowed:Try", "not_allowed:ListComp".
STATIC_RULES = frozenset({
    "encoding", "too_long", "syntax", "too_deep", "import", "while", "definition", "dunder", "private",
    "unknown_name", "unknown_function", "method_call", "call_target", "function_value", "reserved_name",
    "assign_target", "builtin_args", "api_args", "limit_int", "limit_sequence",
})
NOT_ALLOWED_PREFIX = "not_allowed:"

# name -> (fewest positional arguments, most (None: any), keyword names accepted)
BUILTIN_ARITY: dict[str, tuple[int, int | None, frozenset[str]]] = {
    "len": (1, 1, frozenset()),
    "range": (1, 3, frozenset()),
    "min": (1, None, frozenset()),
    "max": (1, None, frozenset()),
    "abs": (1, 1, frozenset()),
    "round": (1, 2, frozenset()),
    "sorted": (1, 1, frozenset({"reverse"})),
    "sum": (1, 2, frozenset()),
    "enumerate": (1, 2, frozenset()),
    "zip": (1, 16, frozenset()),  # its result grows with its arity (16: the most the grammar writes)
    "list": (0, 1, frozenset()),
    "int": (0, 2, frozenset()),
    "float": (0, 1, frozenset()),
    "str": (0, 1, frozenset()),
    "bool": (0, 1, frozenset()),
}
BUILTINS = frozenset(BUILTIN_ARITY)


class Reject(Exception):
    def __init__(self, rule: str, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.rule, self.message, self.line = rule, message, line


# ---------------------------------------------------------------------------------------------------- parsing


def parse(source: str | bytes, limits: Limits) -> ast.Module:
    if isinstance(source, bytes | bytearray | memoryview):
        raw = bytes(source)
        if len(raw) > limits.max_source_bytes:
            raise Reject("too_long", f"source is {len(raw)} bytes, over {limits.max_source_bytes}")
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise Reject("encoding", f"source is not UTF-8: {exc.reason} at byte {exc.start}") from None
    elif isinstance(source, str):
        if len(source) > limits.max_source_bytes:  # a char is at least a byte: no need to encode a huge string
            raise Reject("too_long", f"source is over {limits.max_source_bytes} bytes")
        try:
            size = len(source.encode("utf-8"))
        except UnicodeEncodeError as exc:
            raise Reject("encoding", f"source is not encodable as UTF-8: {exc.reason}") from None
        if size > limits.max_source_bytes:
            raise Reject("too_long", f"source is {size} bytes, over {limits.max_source_bytes}")
        text = source
    else:
        raise Reject("encoding", f"source must be str or bytes, not {type(source).__name__}")
    if "\x00" in text:
        raise Reject("encoding", "source contains a NUL character")
    try:
        with warnings.catch_warnings():
            # warnings (invalid escapes...) must neither print nor, under -W error, change the outcome
            warnings.simplefilter("ignore")
            tree = ast.parse(text, filename="<program>", mode="exec")
    except SyntaxError as exc:
        message = str(exc.msg)
        if "too many nested" in message or "too many levels of indentation" in message:
            raise Reject("too_deep", message, exc.lineno) from None
        if "Exceeds the limit" in message:
            raise Reject("limit_int", message, exc.lineno) from None
        raise Reject("syntax", message, exc.lineno) from None
    except (RecursionError, MemoryError):
        raise Reject("too_deep", "source nested too deeply to parse") from None
    except ValueError as exc:
        raise Reject("syntax", str(exc)) from None
    check_depth(tree, limits.max_depth)
    return tree


def check_depth(tree: ast.Module, max_depth: int) -> None:
    # iterative, so that the recursive checker and interpreter that follow only ever see shallow trees
    stack: list[tuple[ast.AST, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, ast.stmt | ast.expr):
            depth += 1
            if depth > max_depth:
                raise Reject("too_deep", f"statements and expressions nest deeper than {max_depth}",
                              getattr(node, "lineno", None))
        stack.extend((child, depth) for child in ast.iter_child_nodes(node))


# ------------------------------------------------------------------------------------------------ static check

_NAMED_REFUSALS: dict[type, str] = {
    ast.Import: "import", ast.ImportFrom: "import", ast.While: "while",
    ast.FunctionDef: "definition", ast.AsyncFunctionDef: "definition", ast.Lambda: "definition",
    ast.ClassDef: "definition",
}
_BINARY_OPERATORS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Mod, ast.Pow, ast.LShift, ast.RShift,
                     ast.BitOr, ast.BitXor, ast.BitAnd)
_UNARY_OPERATORS = (ast.UAdd, ast.USub, ast.Not, ast.Invert)
_COMPARISONS = (ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Is, ast.IsNot, ast.In, ast.NotIn)


class Checker:
    """Refuses, before anything runs, a program outside the subset or naming what the API lacks."""

    def __init__(self, functions: Mapping[str, Callable[..., Any]], values: Collection[str], limits: Limits) -> None:
        self.functions = functions
        self.values = values
        self.limits = limits
        self.assigned: set[str] = set()

    def check(self, tree: ast.Module) -> None:
        self.assigned = {
            node.id for node in ast.walk(tree) if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store)
        }
        self._block(tree.body, in_loop=False)

    def _refuse(self, node: ast.AST, what: str | None = None) -> None:
        name = what or type(node).__name__
        rule = NOT_ALLOWED_PREFIX + what if what else _NAMED_REFUSALS.get(type(node), NOT_ALLOWED_PREFIX + name)
        raise Reject(rule, f"{name} is not in the allowed subset", getattr(node, "lineno", None))

    def _identifier(self, name: str, line: int | None, what: str) -> None:
        if name.startswith("__") and name.endswith("__"):
            raise Reject("dunder", f"{what} {name!r}: names with double underscores are not allowed", line)
        if name.startswith("_") and not (what == "name" and name == "_"):
            raise Reject("private", f"{what} {name!r}: names starting with an underscore are not allowed", line)

    def _block(self, body: list[ast.stmt], in_loop: bool) -> None:
        for statement in body:
            self._statement(statement, in_loop)

    def _statement(self, node: ast.stmt, in_loop: bool) -> None:
        if isinstance(node, ast.Expr):
            self._expr(node.value)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                self._target(node, target, subscript=True)
            self._expr(node.value)
        elif isinstance(node, ast.AugAssign):
            self._target(node, node.target, subscript=True)
            self._operator(node, node.op)
            self._expr(node.value)
        elif isinstance(node, ast.If):
            self._expr(node.test)
            self._block(node.body, in_loop)
            self._block(node.orelse, in_loop)
        elif isinstance(node, ast.For):
            self._target(node, node.target, subscript=False)
            self._expr(node.iter)
            self._block(node.body, in_loop=True)
            if node.orelse:
                self._refuse(node.orelse[0], "for_else")
        elif isinstance(node, ast.Break | ast.Continue):
            if not in_loop:
                raise Reject("syntax", f"'{type(node).__name__.lower()}' outside a loop", node.lineno)
        elif not isinstance(node, ast.Pass):
            self._refuse(node)

    def _target(self, statement: ast.stmt, node: ast.expr, subscript: bool) -> None:
        line = getattr(node, "lineno", statement.lineno)
        if isinstance(node, ast.Name):
            self._identifier(node.id, line, "name")
            if node.id in self.functions or node.id in BUILTINS:
                raise Reject("reserved_name", f"cannot assign to the function name {node.id!r}", line)
        elif isinstance(node, ast.Tuple) and not isinstance(statement, ast.AugAssign):
            for element in node.elts:
                self._target(statement, element, subscript)
        elif isinstance(node, ast.Subscript) and subscript:
            if isinstance(node.slice, ast.Slice):
                raise Reject("assign_target", "cannot assign to a slice", line)
            self._expr(node.value)
            self._expr(node.slice)
        elif isinstance(node, ast.Starred):
            self._refuse(node)
        else:
            allowed = "names, tuples of names and subscripts" if subscript else "names and tuples of names"
            raise Reject("assign_target", f"cannot assign to {type(node).__name__}: only to {allowed}", line)

    def _operator(self, node: ast.AST, op: ast.AST) -> None:
        if not isinstance(op, _BINARY_OPERATORS):
            self._refuse(node, type(op).__name__)

    def _expr(self, node: ast.expr) -> None:
        line = node.lineno
        if isinstance(node, ast.Name):
            self._identifier(node.id, line, "name")
            if node.id in self.functions or node.id in BUILTINS:
                raise Reject("function_value", f"{node.id!r} is a function: it can only be called", line)
            if node.id not in self.values and node.id not in self.assigned:
                raise Reject("unknown_name", f"name {node.id!r} is neither an API value nor assigned", line)
        elif isinstance(node, ast.Constant):
            self._constant(node)
        elif isinstance(node, ast.List | ast.Tuple):
            for element in node.elts:
                self._expr(element)
        elif isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if key is None:
                    self._refuse(node, "dict_unpacking")
                else:
                    self._expr(key)
                self._expr(value)
        elif isinstance(node, ast.BinOp):
            self._operator(node, node.op)
            self._expr(node.left)
            self._expr(node.right)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, _UNARY_OPERATORS):
                self._refuse(node, type(node.op).__name__)
            self._expr(node.operand)
        elif isinstance(node, ast.BoolOp):
            for value in node.values:
                self._expr(value)
        elif isinstance(node, ast.Compare):
            for op in node.ops:
                if not isinstance(op, _COMPARISONS):
                    self._refuse(node, type(op).__name__)
            self._expr(node.left)
            for comparator in node.comparators:
                self._expr(comparator)
        elif isinstance(node, ast.IfExp):
            self._expr(node.test)
            self._expr(node.body)
            self._expr(node.orelse)
        elif isinstance(node, ast.Call):
            self._call(node)
        elif isinstance(node, ast.Attribute):
            self._identifier(node.attr, line, "attribute")
            self._expr(node.value)
        elif isinstance(node, ast.Subscript):
            self._expr(node.value)
            if isinstance(node.slice, ast.Slice):
                for part in (node.slice.lower, node.slice.upper, node.slice.step):
                    if part is not None:
                        self._expr(part)
            else:
                self._expr(node.slice)
        else:
            self._refuse(node)

    def _constant(self, node: ast.Constant) -> None:
        value = node.value
        if value is None or type(value) in (bool, float):
            return
        if type(value) is int:
            if value.bit_length() > self.limits.max_int_bits:
                raise Reject("limit_int", f"integer literal over {self.limits.max_int_bits} bits", node.lineno)
        elif type(value) is str:
            if len(value) > self.limits.max_sequence:
                message = f"string literal over {self.limits.max_sequence} characters"
                raise Reject("limit_sequence", message, node.lineno)
        elif value is Ellipsis:
            self._refuse(node, "Ellipsis")
        else:
            self._refuse(node, type(value).__name__)

    def _call(self, node: ast.Call) -> None:
        func, line = node.func, node.lineno
        if isinstance(func, ast.Name):
            self._identifier(func.id, line, "function")
            if func.id not in self.functions and func.id not in BUILTINS:
                message = f"{func.id!r} is neither an API function nor an allowed builtin"
                raise Reject("unknown_function", message, line)
        elif isinstance(func, ast.Attribute):
            self._expr(func)
            message = f"method call .{func.attr}(): only API functions and builtins can be called"
            raise Reject("method_call", message, line)
        else:
            self._expr(func)
            raise Reject("call_target", "only API functions and builtins can be called, by name", line)
        names: list[str] = []
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                self._refuse(arg)
        for kw in node.keywords:
            if kw.arg is None:
                self._refuse(kw, "kwargs_unpacking")
            else:
                self._identifier(kw.arg, line, "keyword")
                if kw.arg in names:
                    raise Reject("syntax", f"keyword argument {kw.arg!r} repeated", line)
                names.append(kw.arg)
        if func.id in BUILTINS:
            fewest, most, keywords = BUILTIN_ARITY[func.id]
            count = len(node.args)
            if count < fewest or (most is not None and count > most) or not set(names) <= keywords:
                raise Reject("builtin_args", f"{func.id}() takes {_arity_text(fewest, most, keywords)}", line)
        else:
            self._bind(func.id, len(node.args), names, line)
        for arg in node.args:
            self._expr(arg)
        for kw in node.keywords:
            self._expr(kw.value)

    def _bind(self, name: str, count: int, names: list[str], line: int) -> None:
        try:
            signature = inspect.signature(self.functions[name])
        except (TypeError, ValueError):
            return  # a callable without a signature is checked when it is called
        try:
            signature.bind(*([None] * count), **dict.fromkeys(names))
        except TypeError as exc:
            raise Reject("api_args", f"{name}(): {exc}", line) from None


def _arity_text(fewest: int, most: int | None, keywords: frozenset[str]) -> str:
    count = f"{fewest}" if fewest == most else f"{fewest} or more" if most is None else f"{fewest} to {most}"
    extra = f" and the keywords {', '.join(sorted(keywords))}" if keywords else " and no keywords"
    return f"{count} positional arguments{extra}"

