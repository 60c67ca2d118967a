"""Code-as-policies sandbox: runs a model-written program by walking its parsed AST under a whitelist and limits."""

from __future__ import annotations

import ast
import inspect
import keyword
import operator
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

OK = "ok"
REJECTED = "program_rejected"
ERROR = "program_error"
STATUSES = frozenset({OK, REJECTED, ERROR})

# Rules a program_rejected outcome names; found before anything runs. Node types outside the subset are
# named "not_allowed:<what>" (NOT_ALLOWED_PREFIX), e.g. "not_allowed:Try", "not_allowed:ListComp".
STATIC_RULES = frozenset({
    "encoding", "too_long", "syntax", "too_deep", "import", "while", "definition", "dunder", "private",
    "unknown_name", "unknown_function", "method_call", "call_target", "function_value", "reserved_name",
    "assign_target", "builtin_args", "api_args", "limit_int", "limit_sequence",
})
# Rules a program_error outcome names; "runtime" is an ordinary Python error (ZeroDivisionError, IndexError...).
RUNTIME_RULES = frozenset({
    "runtime", "unsupported", "attribute", "unknown_name", "api_error", "internal",
    "limit_statements", "limit_iterations", "limit_actions", "limit_sequence", "limit_int", "limit_depth",
    "limit_memory", "limit_time",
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
    "zip": (1, None, frozenset()),
    "list": (0, 1, frozenset()),
    "int": (0, 2, frozenset()),
    "float": (0, 1, frozenset()),
    "str": (0, 1, frozenset()),
    "bool": (0, 1, frozenset()),
}
BUILTINS = frozenset(BUILTIN_ARITY)

_TRUSTED_DEPTH = 100  # how deep the API's own data may nest; a guard against cycles, not a policy
_MESSAGE_CHARS = 300
_ROUND_DIGITS = 1000  # round(int, -n) computes 10**n, so n needs a bound even below the int limit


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


class ObjectView:
    """An immutable record of plain data, the only value a program may read attributes of (`obj.centre`).

    Fields are public identifiers; values are None, bool, int, float, str, lists/tuples/dicts of those, or other
    ObjectViews. A program reading a field gets a fresh copy; our own code reads fields as attributes too."""

    __slots__ = ("_fields", "_hash")
    _fields: dict[str, Any]
    _hash: int

    def __init__(self, **fields: Any) -> None:
        for name in fields:
            if not _is_public_identifier(name) or name == "as_dict":
                raise ValueError(f"ObjectView field {name!r} must be a public identifier")
        copied = {name: _plain(value) for name, value in fields.items()}
        object.__setattr__(self, "_fields", copied)
        object.__setattr__(self, "_hash", hash(_freeze(copied)))

    def __getattr__(self, name: str) -> Any:
        fields = object.__getattribute__(self, "_fields")
        if name in fields:
            return _plain(fields[name])
        raise AttributeError(f"ObjectView has no field {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ObjectView is immutable")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("ObjectView is immutable")

    def as_dict(self) -> dict[str, Any]:
        """A copy of the fields."""
        return {name: _plain(value) for name, value in self._fields.items()}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObjectView):
            return NotImplemented
        return self._fields == other._fields

    def __hash__(self) -> int:
        return self._hash

    def __repr__(self) -> str:
        inner = ", ".join(f"{name}={value!r}" for name, value in self._fields.items())
        return f"ObjectView({inner})"

    def __copy__(self) -> ObjectView:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> ObjectView:
        return self

    def __reduce__(self) -> tuple[Any, ...]:
        return (_view_from_fields, (self.as_dict(),))


def _view_from_fields(fields: dict[str, Any]) -> ObjectView:
    return ObjectView(**fields)


@dataclass(frozen=True)
class Api:
    """What a program sees: `values` it may read by name (copied for each run, so a program never changes them),
    `functions` it may call by name (never read as values), and which of those are `actions` (max_actions)."""

    values: Mapping[str, Any] = field(default_factory=dict)
    functions: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    actions: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        for name in [*self.values, *self.functions]:
            if not isinstance(name, str) or not _is_public_identifier(name):
                raise ValueError(f"API name {name!r} must be a public identifier")
            if name in BUILTINS:
                raise ValueError(f"API name {name!r} shadows an allowed builtin")
        if both := set(self.values) & set(self.functions):
            raise ValueError(f"API names both values and functions: {sorted(both)}")
        if stray := set(self.actions) - set(self.functions):
            raise ValueError(f"actions that are not functions: {sorted(stray)}")
        for name, fn in self.functions.items():
            if not callable(fn):
                raise TypeError(f"API function {name!r} is not callable")
        for value in self.values.values():
            _plain(value)


@dataclass(frozen=True)
class ApiCall:
    """One API function call a program made: arguments as passed (copies), the line, and whether it is an action."""

    name: str
    args: tuple[Any, ...]
    kwargs: Mapping[str, Any]
    line: int
    action: bool


@dataclass(frozen=True)
class ProgramOutcome:
    """How a run ended. `calls` holds every API call that returned, in order, also when the run stopped early."""

    status: str
    rule: str | None
    line: int | None
    message: str
    calls: tuple[ApiCall, ...] = ()
    statements: int = 0
    iterations: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == OK

    @property
    def actions(self) -> tuple[ApiCall, ...]:
        return tuple(call for call in self.calls if call.action)


class _Reject(Exception):
    def __init__(self, rule: str, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.rule, self.message, self.line = rule, message, line


class _Halt(Exception):
    def __init__(self, rule: str, message: str) -> None:
        super().__init__(message)
        self.rule, self.message = rule, message


class _Full(Exception):
    pass


def run_program(source: str | bytes, api: Api, limits: Limits = DEFAULT_LIMITS) -> ProgramOutcome:
    """Check `source` against the subset, then run it under `limits`; never raises for any source."""
    start = time.perf_counter()
    interpreter: _Interpreter | None = None
    try:
        try:
            tree = _parse(source, limits)
            _Checker(api, limits).check(tree)
            ready = _Interpreter(api, limits, start + limits.wall_seconds)
        except _Reject as reject:
            return ProgramOutcome(
                REJECTED, reject.rule, reject.line, _clip(reject.message), seconds=time.perf_counter() - start
            )
        except Exception as exc:
            # before the program runs, nothing but the sandbox (or an API changed since it was built) can fail
            return _finish(start, None, ERROR, "internal", f"sandbox bug: {type(exc).__name__}: {_safe_str(exc)}")
        try:
            interpreter = ready
            interpreter.run(tree)
            return _finish(start, interpreter, OK, None, "")
        except _Halt as halt:
            return _finish(start, interpreter, ERROR, halt.rule, halt.message)
        except (ArithmeticError, LookupError, TypeError, ValueError) as exc:
            # the program's own errors, as Python would raise them (a bug of ours can hide among them)
            return _finish(start, interpreter, ERROR, "runtime", f"{type(exc).__name__}: {_safe_str(exc)}")
        except RecursionError:
            return _finish(start, interpreter, ERROR, "limit_depth", "nesting too deep for the interpreter")
        except MemoryError:
            return _finish(start, interpreter, ERROR, "limit_memory", "out of memory")
        except Exception as exc:
            message = f"sandbox bug: {type(exc).__name__}: {_safe_str(exc)}"
            return _finish(start, interpreter, ERROR, "internal", message)
    except Exception:
        # building the outcome itself failed (e.g. memory ran out again while handling the first error)
        return ProgramOutcome(ERROR, "internal", None, "sandbox bug while reporting an outcome")


def _finish(
    start: float, interpreter: _Interpreter | None, status: str, rule: str | None, message: str
) -> ProgramOutcome:
    if interpreter is None:
        return ProgramOutcome(status, rule, None, _clip(message), seconds=time.perf_counter() - start)
    return ProgramOutcome(
        status, rule, interpreter.line if status == ERROR else None, _clip(message), tuple(interpreter.calls),
        interpreter.statements, interpreter.iterations, time.perf_counter() - start,
    )


def _clip(message: str) -> str:
    return message if len(message) <= _MESSAGE_CHARS else message[: _MESSAGE_CHARS - 3] + "..."


def _safe_str(exc: BaseException) -> str:
    try:
        return _clip(str(exc))
    except Exception:
        return "(unprintable)"


def _is_public_identifier(name: str) -> bool:
    return name.isidentifier() and not keyword.iskeyword(name) and not name.startswith("_")


# ---------------------------------------------------------------------------------------------------- parsing


def _parse(source: str | bytes, limits: Limits) -> ast.Module:
    if isinstance(source, bytes | bytearray | memoryview):
        raw = bytes(source)
        if len(raw) > limits.max_source_bytes:
            raise _Reject("too_long", f"source is {len(raw)} bytes, over {limits.max_source_bytes}")
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise _Reject("encoding", f"source is not UTF-8: {exc.reason} at byte {exc.start}") from None
    elif isinstance(source, str):
        if len(source) > limits.max_source_bytes:  # a char is at least a byte: no need to encode a huge string
            raise _Reject("too_long", f"source is over {limits.max_source_bytes} bytes")
        try:
            size = len(source.encode("utf-8"))
        except UnicodeEncodeError as exc:
            raise _Reject("encoding", f"source is not encodable as UTF-8: {exc.reason}") from None
        if size > limits.max_source_bytes:
            raise _Reject("too_long", f"source is {size} bytes, over {limits.max_source_bytes}")
        text = source
    else:
        raise _Reject("encoding", f"source must be str or bytes, not {type(source).__name__}")
    if "\x00" in text:
        raise _Reject("encoding", "source contains a NUL character")
    try:
        with warnings.catch_warnings():
            # warnings (invalid escapes...) must neither print nor, under -W error, change the outcome
            warnings.simplefilter("ignore")
            tree = ast.parse(text, filename="<program>", mode="exec")
    except SyntaxError as exc:
        message = str(exc.msg)
        if "too many nested" in message or "too many levels of indentation" in message:
            raise _Reject("too_deep", message, exc.lineno) from None
        if "Exceeds the limit" in message:
            raise _Reject("limit_int", message, exc.lineno) from None
        raise _Reject("syntax", message, exc.lineno) from None
    except (RecursionError, MemoryError):
        raise _Reject("too_deep", "source nested too deeply to parse") from None
    except ValueError as exc:
        raise _Reject("syntax", str(exc)) from None
    _check_depth(tree, limits.max_depth)
    return tree


def _check_depth(tree: ast.Module, max_depth: int) -> None:
    # iterative, so that the recursive checker and interpreter that follow only ever see shallow trees
    stack: list[tuple[ast.AST, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, ast.stmt | ast.expr):
            depth += 1
            if depth > max_depth:
                raise _Reject("too_deep", f"statements and expressions nest deeper than {max_depth}",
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


class _Checker:
    def __init__(self, api: Api, limits: Limits) -> None:
        self.api = api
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
        raise _Reject(rule, f"{name} is not in the allowed subset", getattr(node, "lineno", None))

    def _identifier(self, name: str, line: int | None, what: str) -> None:
        if name.startswith("__") and name.endswith("__"):
            raise _Reject("dunder", f"{what} {name!r}: names with double underscores are not allowed", line)
        if name.startswith("_") and not (what == "name" and name == "_"):
            raise _Reject("private", f"{what} {name!r}: names starting with an underscore are not allowed", line)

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
                raise _Reject("syntax", f"'{type(node).__name__.lower()}' outside a loop", node.lineno)
        elif not isinstance(node, ast.Pass):
            self._refuse(node)

    def _target(self, statement: ast.stmt, node: ast.expr, subscript: bool) -> None:
        line = getattr(node, "lineno", statement.lineno)
        if isinstance(node, ast.Name):
            self._identifier(node.id, line, "name")
            if node.id in self.api.functions or node.id in BUILTINS:
                raise _Reject("reserved_name", f"cannot assign to the function name {node.id!r}", line)
        elif isinstance(node, ast.Tuple) and not isinstance(statement, ast.AugAssign):
            for element in node.elts:
                self._target(statement, element, subscript)
        elif isinstance(node, ast.Subscript) and subscript:
            if isinstance(node.slice, ast.Slice):
                raise _Reject("assign_target", "cannot assign to a slice", line)
            self._expr(node.value)
            self._expr(node.slice)
        elif isinstance(node, ast.Starred):
            self._refuse(node)
        else:
            allowed = "names, tuples of names and subscripts" if subscript else "names and tuples of names"
            raise _Reject("assign_target", f"cannot assign to {type(node).__name__}: only to {allowed}", line)

    def _operator(self, node: ast.AST, op: ast.AST) -> None:
        if not isinstance(op, _BINARY_OPERATORS):
            self._refuse(node, type(op).__name__)

    def _expr(self, node: ast.expr) -> None:
        line = node.lineno
        if isinstance(node, ast.Name):
            self._identifier(node.id, line, "name")
            if node.id in self.api.functions or node.id in BUILTINS:
                raise _Reject("function_value", f"{node.id!r} is a function: it can only be called", line)
            if node.id not in self.api.values and node.id not in self.assigned:
                raise _Reject("unknown_name", f"name {node.id!r} is neither an API value nor assigned", line)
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
                raise _Reject("limit_int", f"integer literal over {self.limits.max_int_bits} bits", node.lineno)
        elif type(value) is str:
            if len(value) > self.limits.max_sequence:
                message = f"string literal over {self.limits.max_sequence} characters"
                raise _Reject("limit_sequence", message, node.lineno)
        elif value is Ellipsis:
            self._refuse(node, "Ellipsis")
        else:
            self._refuse(node, type(value).__name__)

    def _call(self, node: ast.Call) -> None:
        func, line = node.func, node.lineno
        if isinstance(func, ast.Name):
            self._identifier(func.id, line, "function")
            if func.id not in self.api.functions and func.id not in BUILTINS:
                message = f"{func.id!r} is neither an API function nor an allowed builtin"
                raise _Reject("unknown_function", message, line)
        elif isinstance(func, ast.Attribute):
            self._expr(func)
            message = f"method call .{func.attr}(): only API functions and builtins can be called"
            raise _Reject("method_call", message, line)
        else:
            self._expr(func)
            raise _Reject("call_target", "only API functions and builtins can be called, by name", line)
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
                    raise _Reject("syntax", f"keyword argument {kw.arg!r} repeated", line)
                names.append(kw.arg)
        if func.id in BUILTINS:
            fewest, most, keywords = BUILTIN_ARITY[func.id]
            count = len(node.args)
            if count < fewest or (most is not None and count > most) or not set(names) <= keywords:
                raise _Reject("builtin_args", f"{func.id}() takes {_arity_text(fewest, most, keywords)}", line)
        else:
            self._bind(func.id, len(node.args), names, line)
        for arg in node.args:
            self._expr(arg)
        for kw in node.keywords:
            self._expr(kw.value)

    def _bind(self, name: str, count: int, names: list[str], line: int) -> None:
        try:
            signature = inspect.signature(self.api.functions[name])
        except (TypeError, ValueError):
            return  # a callable without a signature is checked when it is called
        try:
            signature.bind(*([None] * count), **dict.fromkeys(names))
        except TypeError as exc:
            raise _Reject("api_args", f"{name}(): {exc}", line) from None


def _arity_text(fewest: int, most: int | None, keywords: frozenset[str]) -> str:
    count = f"{fewest}" if fewest == most else f"{fewest} or more" if most is None else f"{fewest} to {most}"
    extra = f" and the keywords {', '.join(sorted(keywords))}" if keywords else " and no keywords"
    return f"{count} positional arguments{extra}"


# ---------------------------------------------------------------------------------------------------- values

_ATOMS: frozenset[type] = frozenset({type(None), bool, int, float, str, ObjectView})
_NUMBERS: frozenset[type] = frozenset({bool, int, float})
_INTS: frozenset[type] = frozenset({bool, int})
_SEQUENCES: frozenset[type] = frozenset({str, list, tuple})
_DEEP: frozenset[type] = frozenset({list, tuple, dict, ObjectView})
_NUMBERS_OR_NONE: frozenset[type] = frozenset({bool, int, float, type(None)})


def _plain(value: Any, depth: int = _TRUSTED_DEPTH) -> Any:
    """A copy of the API's own data in exact plain types (subclasses such as numpy floats converted), or TypeError."""
    kind = type(value)
    if kind in _ATOMS:
        return value
    if depth <= 0:
        raise ValueError("plain data nests too deeply (a cycle?)")
    if isinstance(value, list):
        return [_plain(item, depth - 1) for item in value]
    if isinstance(value, tuple):
        items = tuple(_plain(item, depth - 1) for item in value)
        if kind is tuple and all(a is b for a, b in zip(items, value, strict=True)):
            return value
        return items
    if isinstance(value, dict):
        return {_plain(key, depth - 1): _plain(item, depth - 1) for key, item in value.items()}
    if isinstance(value, bool):
        return bool(value)
    if isinstance(value, int):
        return int.__index__(value)
    if isinstance(value, float):
        return float.__float__(value)
    if isinstance(value, str):
        return str.__str__(value)
    raise TypeError(f"not plain data: {kind.__name__}")


def _freeze(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_freeze(item) for item in value)
    if isinstance(value, dict):
        return frozenset((key, _freeze(item)) for key, item in value.items())
    return value


def _type_name(value: Any) -> str:
    return type(value).__name__


def _cost(value: Any) -> int:
    # a rough upper estimate in bytes, counting each element's own object too (CPython's 8-byte pointers, small ints)
    kind = type(value)
    if kind is str:
        return 49 + len(value) * (1 if value.isascii() else 4)
    if kind is dict:
        return 232 + 100 * len(value)
    if kind in (list, tuple):
        return 64 + 40 * len(value)
    return 32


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


class _Interpreter:
    def __init__(self, api: Api, limits: Limits, deadline: float) -> None:
        self.api = api
        self.limits = limits
        self.deadline = deadline
        self.env: dict[str, Any] = {name: _plain(value) for name, value in api.values.items()}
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
            raise _Halt("limit_time", f"ran past {self.limits.wall_seconds} s")

    def _charge(self, cost: int) -> None:
        self.allocated += cost
        if self.allocated > self.limits.max_alloc_bytes:
            raise _Halt("limit_memory", f"allocated more than {self.limits.max_alloc_bytes} bytes (estimated)")

    def _length(self, length: int) -> None:
        if length > self.limits.max_sequence:
            raise _Halt("limit_sequence", f"a sequence of {length} items, over {self.limits.max_sequence}")

    def _new(self, value: Any) -> Any:
        self._length(len(value))
        self._charge(_cost(value))
        return value

    def _int(self, value: Any) -> Any:
        kind = type(value)
        if kind is int:
            if value.bit_length() > self.limits.max_int_bits:
                raise _Halt("limit_int", f"an integer over {self.limits.max_int_bits} bits")
        elif kind is complex:
            raise ValueError("math domain error (complex result)")
        return value

    def _count(self, parts: int) -> None:
        self.nodes += parts
        if self.nodes > self.limits.max_value_nodes:
            raise _Halt("limit_sequence", f"a value of more than {self.limits.max_value_nodes} parts")

    def _enter(self, depth: int) -> None:
        if depth >= self.limits.max_depth:
            raise _Halt("limit_depth", f"a value nested deeper than {self.limits.max_depth} (or a cycle)")
        self._tick()

    def _measure(self, *values: Any) -> None:
        """Bound what Python's own deep operations (==, <, hash, sort) will walk, before they run."""
        self.nodes = 0
        for value in values:
            if type(value) in _DEEP:
                self._count(1)
                self._walk(value, 0)

    def _walk(self, value: Any, depth: int) -> None:
        self._enter(depth)
        kind = type(value)
        if kind is dict:
            self._count(2 * len(value))
            for key, item in value.items():
                if type(key) in _DEEP:
                    self._walk(key, depth + 1)
                if type(item) in _DEEP:
                    self._walk(item, depth + 1)
        else:
            items = value._fields.values() if kind is ObjectView else value
            self._count(len(items))
            if _DEEP.isdisjoint(map(type, items)):  # a flat sequence, checked at C speed
                return
            for item in items:
                if type(item) in _DEEP:
                    self._walk(item, depth + 1)

    def _export(self, value: Any) -> Any:
        """A bounded deep copy of a program value for our own code (ranges become lists)."""
        self.nodes = 0
        self._count(1)
        return self._copy(value, 0)

    def _copy(self, value: Any, depth: int) -> Any:
        kind = type(value)
        if kind in _ATOMS:
            return value
        self._enter(depth)
        result: Any
        if kind is list or kind is tuple:
            self._count(len(value))
            if _ATOMS.issuperset(map(type, value)):
                result = list(value) if kind is list else value
            else:
                items = [item if type(item) in _ATOMS else self._copy(item, depth + 1) for item in value]
                result = items if kind is list else tuple(items)
        elif kind is dict:
            self._count(2 * len(value))
            result = {
                key if type(key) in _ATOMS else self._copy(key, depth + 1): (
                    item if type(item) in _ATOMS else self._copy(item, depth + 1)
                )
                for key, item in value.items()
            }
        elif kind is range:
            self._length(len(value))
            self._count(len(value))
            result = list(value)
        else:
            raise _Halt("internal", f"sandbox bug: a {kind.__name__} value inside the program")
        self._charge(_cost(result))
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
            raise _Halt("limit_statements", f"ran more than {self.limits.max_statements} statements")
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
            raise _Halt("internal", f"sandbox bug: unchecked statement {type(node).__name__}")
        return 0

    def _for(self, node: ast.For) -> None:
        iterable = self._eval(node.iter)
        for item in self._items(iterable):
            self.line = node.lineno
            if self.iterations >= self.limits.max_iterations:
                raise _Halt("limit_iterations", f"ran more than {self.limits.max_iterations} loop iterations")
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
                    raise _Halt("runtime", f"RuntimeError: {exc}") from None
                yield key
        else:
            raise TypeError(f"'{_type_name(value)}' object is not iterable")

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
            raise _Halt("internal", f"sandbox bug: unchecked target {type(target).__name__}")

    def _unpack(self, value: Any, count: int) -> list[Any]:
        if type(value) not in (list, tuple, str, range, dict):
            raise TypeError(f"cannot unpack non-iterable {_type_name(value)} object")
        length = len(value)
        if length > count:
            raise ValueError(f"too many values to unpack (expected {count})")
        if length < count:
            raise ValueError(f"not enough values to unpack (expected {count}, got {length})")
        return list(value)

    def _store(self, container: Any, key: Any, value: Any) -> None:
        kind = type(container)
        if kind is list:
            if type(key) not in _INTS:
                raise TypeError(f"list indices must be integers, not {_type_name(key)}")
            container[key] = value
        elif kind is dict:
            self._hashable(key)
            if key not in container:
                self._length(len(container) + 1)
                self._charge(100)
            container[key] = value
        else:
            raise TypeError(f"'{_type_name(container)}' object does not support item assignment")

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
            raise _Halt("internal", f"sandbox bug: unchecked target {type(target).__name__}")

    # -- expressions

    def _eval(self, node: ast.expr) -> Any:
        self.line = node.lineno
        self._tick()
        return self.expressions[type(node)](node)

    def _lookup(self, name: str) -> Any:
        try:
            return self.env[name]
        except KeyError:
            raise _Halt("unknown_name", f"name {name!r} is not defined here") from None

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
        if left_kind in _NUMBERS and right_kind in _NUMBERS:
            if kind is ast.Pow:
                self._check_power(left, right)
            elif kind is ast.LShift:
                self._check_shift(left, right)
            return self._int(_ARITHMETIC[kind](left, right))
        if kind is ast.Add and left_kind is right_kind and left_kind in _SEQUENCES:
            self._length(len(left) + len(right))
            return self._new(left + right)
        if kind is ast.Mult:
            if left_kind in _SEQUENCES and right_kind in _INTS:
                return self._repeat(left, right)
            if right_kind in _SEQUENCES and left_kind in _INTS:
                return self._repeat(right, left)
        if kind is ast.Mod and left_kind is str:
            raise _Halt("unsupported", "string formatting with % is not in the subset")
        names = f"'{left_kind.__name__}' and '{right_kind.__name__}'"
        raise TypeError(f"unsupported operand type(s) for {_SYMBOLS[kind]}: {names}")

    def _check_power(self, base: Any, exponent: Any) -> None:
        if type(base) not in _INTS or type(exponent) not in _INTS or exponent <= 0 or abs(base) <= 1:
            return
        # the result has more than (bits(base) - 1) * exponent bits: refuse before computing it
        if (abs(base).bit_length() - 1) * exponent >= self.limits.max_int_bits:
            raise _Halt("limit_int", f"an integer over {self.limits.max_int_bits} bits")

    def _check_shift(self, value: Any, shift: Any) -> None:
        if type(value) not in _INTS or type(shift) not in _INTS or value == 0 or shift <= 0:
            return
        if abs(value).bit_length() + shift > self.limits.max_int_bits:
            raise _Halt("limit_int", f"an integer over {self.limits.max_int_bits} bits")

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
        if type(operand) not in _NUMBERS or (kind is ast.Invert and type(operand) is float):
            symbol = {ast.USub: "-", ast.UAdd: "+", ast.Invert: "~"}[kind]
            raise TypeError(f"bad operand type for unary {symbol}: '{_type_name(operand)}'")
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
        if type(left) in _DEEP or type(right) in _DEEP:
            self._measure(left, right)
        return bool(_ORDERINGS[kind](left, right))

    def _contains(self, container: Any, item: Any) -> bool:
        kind = type(container)
        if kind is str:
            if type(item) is not str:
                raise TypeError(f"'in <string>' requires string as left operand, not {_type_name(item)}")
            return item in container
        if kind is list or kind is tuple:
            self._measure(container, item)
            return item in container
        if kind is dict:
            self._hashable(item)
            return item in container
        if kind is range:
            # Python scans a range element by element for anything but an int: answer without the scan
            if type(item) in _INTS:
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
            message = f"cannot read .{node.attr} of a {_type_name(value)}: only described objects have attributes"
            raise _Halt("attribute", message)
        fields = value._fields
        if node.attr not in fields:
            known = ", ".join(fields)
            raise _Halt("attribute", f"an object has no field {node.attr!r} (fields: {known})")
        result = fields[node.attr]
        if type(result) in _ATOMS:
            return result
        copied = _plain(result)
        self._measure(copied)
        self._charge(40 * self.nodes)
        return copied

    def _subscript(self, node: ast.Subscript) -> Any:
        container = self._eval(node.value)
        index = node.slice
        if isinstance(index, ast.Slice):
            parts = [None if part is None else self._eval(part) for part in (index.lower, index.upper, index.step)]
            for part in parts:
                if part is not None and type(part) not in _INTS:
                    raise TypeError("slice indices must be integers or None")
            return self._item(container, slice(*parts))
        return self._item(container, self._eval(index))

    def _item(self, container: Any, key: Any) -> Any:
        kind = type(container)
        if kind in (list, tuple, str, range):
            if type(key) is slice:
                result = container[key]
                return result if kind is range else self._new(result)
            if type(key) not in _INTS:
                raise TypeError(f"{kind.__name__} indices must be integers or slices, not {_type_name(key)}")
            return container[key]
        if kind is dict:
            self._hashable(key)
            if key not in container:
                raise _Halt("runtime", f"KeyError: {self._short(key)}")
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
                raise _Halt("limit_actions", f"more than {self.limits.max_actions} actions")
            self.actions += 1
        passed = [self._export(arg) for arg in args]
        passed_kw = {key: self._export(value) for key, value in kwargs.items()}
        recorded = ApiCall(name, tuple(self._export(arg) for arg in args),
                           {key: self._export(value) for key, value in kwargs.items()}, line, action)
        try:
            result = self.api.functions[name](*passed, **passed_kw)
        except Exception as exc:
            raise _Halt("api_error", f"{name}(): {type(exc).__name__}: {_safe_str(exc)}") from None
        self.calls.append(recorded)
        self._tick()
        try:
            returned = _plain(result, self.limits.max_depth)
        except (TypeError, ValueError) as exc:
            raise _Halt("internal", f"API function {name} returned {exc}") from None
        self._measure(returned)
        self._charge(40 * self.nodes)
        return returned

    # -- builtins

    def _sequence(self, value: Any) -> Any:
        """Something Python's builtins may iterate in one go: its length is checked first."""
        kind = type(value)
        if kind in _SEQUENCES:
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
            raise TypeError(f"object of type '{_type_name(value)}' has no len()")
        return len(value)

    def _b_range(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        for arg in args:
            if type(arg) not in _INTS:
                raise TypeError(f"'{_type_name(arg)}' object cannot be interpreted as an integer")
        return range(*args)

    def _extreme(self, args: list[Any], pick: Callable[[Any], Any], name: str) -> Any:
        items = self._sequence(args[0]) if len(args) == 1 else args
        self._measure(items if type(items) in _DEEP else ())
        if not items:
            raise ValueError(f"{name}() arg is an empty sequence")
        return pick(items)

    def _b_min(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._extreme(args, min, "min")

    def _b_max(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._extreme(args, max, "max")

    def _b_abs(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if type(args[0]) not in _NUMBERS:
            raise TypeError(f"bad operand type for abs(): '{_type_name(args[0])}'")
        return abs(args[0])

    def _b_round(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        value = args[0]
        digits = args[1] if len(args) > 1 else None
        if type(value) not in _NUMBERS:
            raise TypeError(f"type {_type_name(value)} doesn't define __round__ method")
        if digits is None:
            return self._int(round(value))
        if type(digits) not in _INTS:
            raise TypeError(f"'{_type_name(digits)}' object cannot be interpreted as an integer")
        if abs(digits) > _ROUND_DIGITS:
            raise _Halt("limit_int", f"round() to more than {_ROUND_DIGITS} digits")
        return self._int(round(value, digits))

    def _b_sorted(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        items = self._sequence(args[0])
        reverse = kwargs.get("reverse", False)
        if type(reverse) not in _INTS:
            raise TypeError(f"'{_type_name(reverse)}' object cannot be interpreted as an integer")
        self._measure(items)
        return self._new(sorted(items, reverse=bool(reverse)))

    def _b_sum(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        items = self._sequence(args[0])
        start = args[1] if len(args) > 1 else 0
        if type(start) not in _NUMBERS or any(type(item) not in _NUMBERS for item in items):
            raise _Halt("unsupported", "sum() adds numbers only in the subset")
        return self._int(sum(items, start))

    def _b_enumerate(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        items = self._sequence(args[0])
        start = args[1] if len(args) > 1 else 0
        if type(start) not in _INTS:
            raise TypeError(f"'{_type_name(start)}' object cannot be interpreted as an integer")
        self._int(start + len(items))
        result = self._new(list(enumerate(items, start)))
        self._charge(_cost((0, 0)) * len(result))
        return result

    def _b_zip(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        sequences = [self._sequence(arg) for arg in args]
        result = self._new(list(zip(*sequences, strict=False)))
        self._charge(_cost(tuple(sequences)) * len(result))
        return result

    def _b_list(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        return self._new(list(self._sequence(args[0]))) if args else self._new([])

    def _b_int(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if not args:
            return 0
        value = args[0]
        if len(args) == 2:
            if type(value) is not str or type(args[1]) not in _INTS:
                raise TypeError("int() can't convert non-string with explicit base")
            return self._int(int(value, args[1]))
        if type(value) not in (*_NUMBERS, str):
            raise TypeError(f"int() argument must be a string or a real number, not '{_type_name(value)}'")
        return self._int(int(value))

    def _b_float(self, args: list[Any], kwargs: dict[str, Any]) -> Any:
        if not args:
            return 0.0
        if type(args[0]) not in (*_NUMBERS, str):
            raise TypeError(f"float() argument must be a string or a real number, not '{_type_name(args[0])}'")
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
            raise _Halt("limit_sequence", f"a string of more than {budget} characters") from None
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
            raise _Halt("limit_depth", f"a value nested deeper than {self.limits.max_depth} (or a cycle)")

        def emit(text: str) -> None:
            budget[0] -= len(text)
            parts.append(text)
            if budget[0] < 0:
                raise _Full
            if len(parts) & 1023 == 0:
                self._tick()

        kind = type(value)
        if (kind is list or kind is tuple) and _NUMBERS_OR_NONE.issuperset(map(type, value)):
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
