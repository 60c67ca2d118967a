"""The subset check's every refusal, exactly: the rule, the message and the line it names, and what it lets by."""

from __future__ import annotations

import ast
from typing import Any

import pytest

from nlap_local.policy.cap.limits import DEFAULT_LIMITS, Limits
from nlap_local.policy.cap.subset import BUILTIN_ARITY, Checker, Reject, check_depth, parse


def pick_place(from_xy: Any, to_xy: Any, rotation: float = 0) -> None:
    """An API function with a signature to bind against."""


FUNCTIONS = {"pick_place": pick_place, "unsigned": max}  # max: a builtin without a signature
VALUES = ("objects", "answer")


def check(source: str, limits: Limits = DEFAULT_LIMITS) -> None:
    Checker(FUNCTIONS, VALUES, limits).check(parse(source, limits))


def refusal(source: str | bytes, limits: Limits = DEFAULT_LIMITS) -> tuple[str, str, int | None]:
    with pytest.raises(Reject) as caught:
        if isinstance(source, str) and limits is DEFAULT_LIMITS:
            check(source)
        else:
            Checker(FUNCTIONS, VALUES, limits).check(parse(source, limits))
    return caught.value.rule, caught.value.message, caught.value.line


SMALL = Limits(max_source_bytes=10, max_depth=3, max_int_bits=8, max_sequence=3)


@pytest.mark.parametrize(("source", "expected"), [
    (b"x = 12345678", ("too_long", "source is 12 bytes, over 10", None)),
    ("x = 12345678", ("too_long", "source is over 10 bytes", None)),
    ("x = 'éééé'", ("too_long", "source is 14 bytes, over 10", None)),
    (b"x = '\xff'", ("encoding", "source is not UTF-8: invalid start byte at byte 5", None)),
    ("x = '\ud800'", ("encoding", "source is not encodable as UTF-8: surrogates not allowed", None)),
    (b"x\x00", ("encoding", "source contains a NUL character", None)),
    ("x = (", ("syntax", "'(' was never closed", 1)),
    ("x=1\nx=1+", ("syntax", "invalid syntax", 2)),
])
def test_parse_refuses_what_is_no_program(source: str | bytes, expected: tuple[str, str, int | None]) -> None:
    with pytest.raises(Reject) as caught:
        parse(source, SMALL)
    assert (caught.value.rule, caught.value.message, caught.value.line) == expected


def test_parse_accepts_bytes_of_every_kind_and_a_bom() -> None:
    for source in (b"x = 1", bytearray(b"x = 1"), memoryview(b"x = 1"), b"\xef\xbb\xbfx = 1", "x = 1"):
        assert ast.dump(parse(source, SMALL)) == ast.dump(ast.parse("x = 1"))
    assert parse(b"x = 12345", Limits(max_source_bytes=9)) is not None  # exactly the limit
    assert parse("x = 12345", Limits(max_source_bytes=9)) is not None
    with pytest.raises(Reject, match=r"^source must be str or bytes, not int$") as caught:
        parse(7, SMALL)  # type: ignore[arg-type]
    assert caught.value.rule == "encoding"


def test_parse_names_numbers_past_pythons_limit_and_parser_depth() -> None:
    with pytest.raises(Reject) as caught:
        parse("x = " + "1" * 5000, DEFAULT_LIMITS)
    assert caught.value.rule == "limit_int" and caught.value.message.startswith("Exceeds the limit (4300 digits)")
    assert caught.value.line == 1
    with pytest.raises(Reject) as caught:
        parse("x = 1\nx = " + "(" * 250 + ")" * 250, DEFAULT_LIMITS)
    assert (caught.value.rule, caught.value.message, caught.value.line) == ("too_deep", "too many nested parentheses", 2)
    deep = "".join(" " * i + "if answer:\n" for i in range(101)) + " " * 101 + "pass\n"
    with pytest.raises(Reject) as caught:
        parse(deep, Limits(max_source_bytes=100_000))
    assert (caught.value.rule, caught.value.message) == ("too_deep", "too many levels of indentation")


def test_a_source_too_deep_for_the_parser_itself_is_too_deep() -> None:
    roomy = Limits(max_source_bytes=1_000_000)
    for source in ("1" + "+1" * 200_000, "-" * 200_000 + "1"):  # RecursionError, MemoryError inside ast.parse
        with pytest.raises(Reject) as caught:
            parse(source, roomy)
        assert (caught.value.rule, caught.value.message, caught.value.line) == (
            "too_deep", "source nested too deeply to parse", None)


def test_depth_counts_statements_and_expressions_up_to_the_limit() -> None:
    tree = ast.parse("if answer:\n    x = -1")  # if, assign, unary op, constant: 4 deep
    check_depth(tree, 4)
    with pytest.raises(Reject) as caught:
        check_depth(tree, 3)
    assert (caught.value.rule, caught.value.message, caught.value.line) == (
        "too_deep", "statements and expressions nest deeper than 3", 2)
    assert refusal("x = [[[[1]]]]", Limits(max_depth=3)) == ("too_deep", "statements and expressions nest deeper than 3", 1)


@pytest.mark.parametrize(("source", "expected"), [
    ("import os", ("import", "Import is not in the allowed subset", 1)),
    ("x = 1\nfrom os import path", ("import", "ImportFrom is not in the allowed subset", 2)),
    ("while answer:\n    pass", ("while", "While is not in the allowed subset", 1)),
    ("def f():\n    pass", ("definition", "FunctionDef is not in the allowed subset", 1)),
    ("class C:\n    pass", ("definition", "ClassDef is not in the allowed subset", 1)),
    ("f = lambda: 1", ("definition", "Lambda is not in the allowed subset", 1)),
    ("try:\n    pass\nexcept Exception:\n    pass", ("not_allowed:Try", "Try is not in the allowed subset", 1)),
    ("del answer", ("not_allowed:Delete", "Delete is not in the allowed subset", 1)),
    ("x = [i for i in objects]", ("not_allowed:ListComp", "ListComp is not in the allowed subset", 1)),
    ("x = {1, 2}", ("not_allowed:Set", "Set is not in the allowed subset", 1)),
    ("x = f'{answer}'", ("not_allowed:JoinedStr", "JoinedStr is not in the allowed subset", 1)),
    ("x = [*objects]", ("not_allowed:Starred", "Starred is not in the allowed subset", 1)),
    ("x = ...", ("not_allowed:Ellipsis", "Ellipsis is not in the allowed subset", 1)),
    ("x = b'a'", ("not_allowed:bytes", "bytes is not in the allowed subset", 1)),
    ("x = 2j", ("not_allowed:complex", "complex is not in the allowed subset", 1)),
    ("x = answer @ answer", ("not_allowed:MatMult", "MatMult is not in the allowed subset", 1)),
    ("x = 1\nx @= answer", ("not_allowed:MatMult", "MatMult is not in the allowed subset", 2)),
    ("x = {**answer}", ("not_allowed:dict_unpacking", "dict_unpacking is not in the allowed subset", 1)),
    ("pick_place(**answer)", ("not_allowed:kwargs_unpacking", "kwargs_unpacking is not in the allowed subset", 1)),
    ("pick_place(*objects)", ("not_allowed:Starred", "Starred is not in the allowed subset", 1)),
    ("for i in objects:\n    pass\nelse:\n    x = 1", ("not_allowed:for_else", "for_else is not in the allowed subset", 4)),
    ("*a, b = objects", ("not_allowed:Starred", "Starred is not in the allowed subset", 1)),
])
def test_what_is_outside_the_subset_is_named(source: str, expected: tuple[str, str, int]) -> None:
    assert refusal(source) == expected


@pytest.mark.parametrize(("source", "expected"), [
    ("x = objects.__class__", ("dunder", "attribute '__class__': names with double underscores are not allowed", 1)),
    ("__x__ = 1", ("dunder", "name '__x__': names with double underscores are not allowed", 1)),
    ("x = __builtins__", ("dunder", "name '__builtins__': names with double underscores are not allowed", 1)),
    ("_x = 1", ("private", "name '_x': names starting with an underscore are not allowed", 1)),
    ("__x = 1", ("private", "name '__x': names starting with an underscore are not allowed", 1)),
    ("x = objects._fields", ("private", "attribute '_fields': names starting with an underscore are not allowed", 1)),
    ("x = objects._", ("private", "attribute '_': names starting with an underscore are not allowed", 1)),
    ("_p(1)", ("private", "function '_p': names starting with an underscore are not allowed", 1)),
    ("pick_place(1, _to=2)", ("private", "keyword '_to': names starting with an underscore are not allowed", 1)),
    ("pick_place(1, __to__=2)", ("dunder", "keyword '__to__': names with double underscores are not allowed", 1)),
])
def test_hidden_names_are_refused_with_what_they_name(source: str, expected: tuple[str, str, int]) -> None:
    assert refusal(source) == expected


def test_a_lone_underscore_is_an_ordinary_name() -> None:
    check("for _ in objects:\n    x = _\nx__ = 1")


@pytest.mark.parametrize(("source", "expected"), [
    ("len = 1", ("reserved_name", "cannot assign to the function name 'len'", 1)),
    ("(a,\n len) = objects", ("reserved_name", "cannot assign to the function name 'len'", 2)),
    ("x = 1\npick_place, y = objects", ("reserved_name", "cannot assign to the function name 'pick_place'", 2)),
    ("for zip in objects:\n    pass", ("reserved_name", "cannot assign to the function name 'zip'", 1)),
    ("x = [1]\nx[0:1] = [2]", ("assign_target", "cannot assign to a slice", 2)),
    ("objects.id = 1", ("assign_target", "cannot assign to Attribute: only to names, tuples of names and subscripts", 1)),
    ("x = [0]\nfor x[0] in objects:\n    pass", ("assign_target", "cannot assign to Subscript: only to names and tuples of names", 2)),
    ("[a, b] = objects", ("assign_target", "cannot assign to List: only to names, tuples of names and subscripts", 1)),
    ("x = len", ("function_value", "'len' is a function: it can only be called", 1)),
    ("x = pick_place", ("function_value", "'pick_place' is a function: it can only be called", 1)),
    ("x = unknown", ("unknown_name", "name 'unknown' is neither an API value nor assigned", 1)),
    ("x = 1\nx[unknown] = 2", ("unknown_name", "name 'unknown' is neither an API value nor assigned", 2)),
    ("objects[0] += nothing", ("unknown_name", "name 'nothing' is neither an API value nor assigned", 1)),
])
def test_assignments_and_names_are_checked(source: str, expected: tuple[str, str, int]) -> None:
    assert refusal(source) == expected


def test_names_assigned_anywhere_may_be_read_anywhere() -> None:
    check("if answer:\n    y = x\nelse:\n    x = 1\nx = [1, 2]\nx[0], z = 3, 4\nx[0] += z\nfor a, b in objects:\n    break")


@pytest.mark.parametrize(("source", "expected"), [
    ("x = 2 ** 300", ("limit_int", "integer literal over 256 bits", 1)),
    ("x = 'abcd'", ("limit_sequence", "string literal over 3 characters", 1)),
])
def test_literals_are_held_to_the_limits(source: str, expected: tuple[str, str, int]) -> None:
    limits = Limits(max_sequence=3) if "'" in source else DEFAULT_LIMITS
    literal = "x = " + str(2 ** 300) if "**" in source else source
    assert refusal(literal, limits) == expected


def test_literals_at_the_limits_pass() -> None:
    check("x = " + str(2 ** 256 - 1) + "\ny = -" + str(2 ** 256 - 1))
    check("x = 'abc'\ny = None\nz = True\nw = 1.5", Limits(max_sequence=3))


@pytest.mark.parametrize(("source", "expected"), [
    ("foo(1)", ("unknown_function", "'foo' is neither an API function nor an allowed builtin", 1)),
    ("x = [1]\nx.append(1)", ("method_call", "method call .append(): only API functions and builtins can be called", 2)),
    ("objects.__len__()", ("dunder", "attribute '__len__': names with double underscores are not allowed", 1)),
    ("objects[0]()", ("call_target", "only API functions and builtins can be called, by name", 1)),
    ("unknown[0]()", ("unknown_name", "name 'unknown' is neither an API value nor assigned", 1)),
    ("len()", ("builtin_args", "len() takes 1 positional arguments and no keywords", 1)),
    ("len(objects, objects)", ("builtin_args", "len() takes 1 positional arguments and no keywords", 1)),
    ("range(1, 2, 3, 4)", ("builtin_args", "range() takes 1 to 3 positional arguments and no keywords", 1)),
    ("min()", ("builtin_args", "min() takes 1 or more positional arguments and no keywords", 1)),
    ("sorted(objects, key=answer)", ("builtin_args", "sorted() takes 1 positional arguments and the keywords reverse", 1)),
    ("list(objects, objects)", ("builtin_args", "list() takes 0 to 1 positional arguments and no keywords", 1)),
    ("zip(" + ", ".join(["objects"] * 17) + ")", ("builtin_args", "zip() takes 1 to 16 positional arguments and no keywords", 1)),
    ("pick_place(1)", ("api_args", "pick_place(): missing a required argument: 'to_xy'", 1)),
    ("pick_place(1, 2, 3, 4)", ("api_args", "pick_place(): too many positional arguments", 1)),
    ("pick_place(1, 2, speed=3)", ("api_args", "pick_place(): got an unexpected keyword argument 'speed'", 1)),
    ("pick_place(1, unknown)", ("unknown_name", "name 'unknown' is neither an API value nor assigned", 1)),
    ("pick_place(1, 2, rotation=unknown)", ("unknown_name", "name 'unknown' is neither an API value nor assigned", 1)),
])
def test_calls_name_only_functions_with_arguments_they_take(source: str, expected: tuple[str, str, int]) -> None:
    assert refusal(source) == expected


def test_calls_within_their_arity_pass() -> None:
    check("x = len(objects)\nrange(1)\nrange(1, 2, 3)\nmin(1, 2, 3, 4, 5)\nsorted(objects, reverse=True)\nlist()\n"
          "zip(" + ", ".join(["objects"] * 16) + ")\npick_place(1, 2)\npick_place(1, to_xy=2, rotation=3)\n"
          "unsigned(1, 2, 3)\nint()\nround(1.5, 1)\nsum(objects, 0)\nenumerate(objects, 1)")


def test_every_builtin_arity_is_the_one_documented() -> None:
    assert {name: (low, high, sorted(kw)) for name, (low, high, kw) in BUILTIN_ARITY.items()} == {
        "len": (1, 1, []), "range": (1, 3, []), "min": (1, None, []), "max": (1, None, []), "abs": (1, 1, []),
        "round": (1, 2, []), "sorted": (1, 1, ["reverse"]), "sum": (1, 2, []), "enumerate": (1, 2, []),
        "zip": (1, 16, []), "list": (0, 1, []), "int": (0, 2, []), "float": (0, 1, []), "str": (0, 1, []),
        "bool": (0, 1, [])}


def test_break_and_continue_belong_in_a_loop() -> None:
    assert refusal("break") == ("syntax", "'break' outside a loop", 1)
    assert refusal("if answer:\n    continue") == ("syntax", "'continue' outside a loop", 2)
    check("for i in objects:\n    if i:\n        continue\n    break\nif answer:\n    pass\nelse:\n    pass")
    check("for i in objects:\n    if i:\n        pass\n    else:\n        break")


def test_a_repeated_keyword_is_refused() -> None:
    tree = ast.parse("pick_place(1, to_xy=2)")
    call = tree.body[0].value  # type: ignore[attr-defined]
    call.keywords.append(ast.keyword("to_xy", ast.Constant(3)))  # the parser itself refuses one in source
    with pytest.raises(Reject) as caught:
        Checker(FUNCTIONS, VALUES, DEFAULT_LIMITS).check(tree)
    assert (caught.value.rule, caught.value.message, caught.value.line) == (
        "syntax", "keyword argument 'to_xy' repeated", 1)


def test_every_expression_kind_the_subset_has_is_checked_inside() -> None:
    for source in ("x = -unknown", "x = not unknown", "x = answer and unknown", "x = answer < unknown",
                   "x = 1 if answer else unknown", "x = unknown if answer else 1", "x = objects[unknown]",
                   "x = objects[1:unknown]", "x = objects[unknown:2]", "x = objects[::unknown]",
                   "x = {unknown: 1}", "x = {1: unknown}", "x = (1, unknown)", "x = unknown.id", "x = 1 + unknown",
                   "x = unknown + 1", "x = answer < 1 < unknown", "x = unknown < 1", "if unknown:\n    pass",
                   "for i in unknown:\n    pass", "if answer:\n    x = unknown", "if answer:\n    pass\nelse:\n    x = unknown",
                   "for i in objects:\n    x = unknown", "unknown"):
        assert refusal(source)[:2] == ("unknown_name", "name 'unknown' is neither an API value nor assigned"), source
    check("x = -answer\ny = +answer\nz = ~answer\nw = not answer\nv = answer is None\nu = answer in objects\n"
          "t = objects[1:2:1]\ns = objects[:]\nr = {1: [2, (3,)]}\nq = 1 // 2 % 3 - 4 * 5 / 6 ** 7 << 1 >> 1 | 1 ^ 1 & 1")
