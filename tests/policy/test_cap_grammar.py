"""The code-as-policies grammar: it compiles under llguidance, takes the subset's programs and refuses the rest,
its bounds hold, and it never lets a program through that the sandbox rejects. No model is needed: the
matchers run on a vocabulary of the 256 bytes (plus a few longer pieces where masks are tested)."""

from __future__ import annotations

import ast
import math
import random
from collections.abc import Sequence
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from nlap_local.policy.cap.grammar import (
    ELIFS_COUNTED,
    LEVEL_OPERATORS,
    MAX_NESTING,
    NAME_CHARS,
    program_grammar,
)
from nlap_local.policy.cap.sandbox import (
    BUILTIN_ARITY,
    BUILTINS,
    DEFAULT_LIMITS,
    ERROR,
    OK,
    REJECTED,
    Api,
    Limits,
    ObjectView,
    ProgramOutcome,
    run_program,
)
from tests.backends.backend_helpers import require_module
from tests.policy.test_cap_sandbox import (
    BUILTINS_LIKE_PYTHON,
    CORPUS,
    DICTS_AND_KEYWORDS,
    PROGRAMS,
    RED_PICKS,
    STATEMENTS_AND_EXPRESSIONS,
    TEXTS,
    make_api,
)

EOS = 256
RUN_LIMITS = Limits(max_statements=2_000, max_iterations=1_000, wall_seconds=1.0)  # depth stays the default
# What the grammar cannot see and leaves to the sandbox: a name read but never assigned, arguments an API
# function's signature refuses, one keyword given twice, a source over max_source_bytes (code lines are bounded
# by their structure, not in characters).
LEFT_TO_THE_SANDBOX = frozenset({"unknown_name", "api_args", "too_long"})


class ByteVocabulary:
    """A tokenizer for llguidance.TokenizerWrapper: every byte is a token, then end-of-sequence, then `pieces`
    (longer tokens, which a greedy longest match prefers)."""

    eos_token_id = EOS
    bos_token_id = None

    def __init__(self, pieces: Sequence[bytes] = ()) -> None:
        self.special_token_ids = [EOS]
        self.tokens = [bytes([i]) for i in range(256)] + [b"<|eos|>"] + list(pieces)
        self._longest = sorted(((t, i) for i, t in enumerate(self.tokens) if i != EOS and len(t) > 1),
                               key=lambda item: -len(item[0]))

    def __call__(self, text: bytes | str) -> list[int]:
        data = text.encode() if isinstance(text, str) else bytes(text)
        out, at = [], 0
        while at < len(data):
            for piece, index in self._longest:
                if data.startswith(piece, at):
                    out.append(index)
                    at += len(piece)
                    break
            else:
                out.append(data[at])
                at += 1
        return out


class Checker:
    """One compiled grammar: whether it takes a whole text, and how far it gets."""

    def __init__(self, llg: Any, tokenizer: Any, grammar: str) -> None:
        self.grammar, self.tokenizer = grammar, tokenizer
        self.matcher = llg.LLMatcher(tokenizer, grammar, log_level=0)
        assert not self.matcher.is_error(), self.matcher.get_error()

    def fed(self, source: str | bytes) -> tuple[Any, int, int]:
        data = list(source.encode("utf-8", "surrogatepass") if isinstance(source, str) else source)
        matcher = self.matcher.deep_copy()
        return matcher, matcher.try_consume_tokens(data), len(data)

    def accepts(self, source: str | bytes) -> bool:
        matcher, taken, length = self.fed(source)
        return taken == length and bool(matcher.is_accepting())


@pytest.fixture(scope="module")
def llg() -> Any:
    require_module("llguidance")
    import llguidance

    return llguidance


@pytest.fixture(scope="module")
def bytes_tokenizer(llg: Any) -> Any:
    return llg.LLTokenizer(llg.TokenizerWrapper(ByteVocabulary()))


def checker(llg: Any, tokenizer: Any, values: Sequence[str], functions: Sequence[str], **options: Any) -> Checker:
    return Checker(llg, tokenizer, program_grammar(values, functions, **options))


# ------------------------------------------------------------------------------------------- a tabletop API


def tabletop_scene() -> list[ObjectView]:
    return [
        ObjectView(id=1, shape="bowl", texture="green", center=(512.0, 600.0), size=(180.0, 120.0)),
        ObjectView(id=2, shape="block", texture="red", center=(300.0, 420.0), size=(60.0, 60.0)),
        ObjectView(id=3, shape="heart", texture="red", center=(800.0, 380.0), size=(70.0, 64.0)),
        ObjectView(id=4, shape="pan", texture="yellow", center=(1500.0, 700.0), size=(220.0, 150.0)),
        ObjectView(id=5, shape="block", texture="yellow", center=(1200.0, 300.0), size=(60.0, 60.0)),
    ]


def tabletop_prompt() -> list[ObjectView]:
    return [ObjectView(id=11, shape="heart", texture="red", center=(900.0, 500.0), size=(70.0, 64.0)),
            ObjectView(id=12, shape="block", texture="red", center=(200.0, 800.0), size=(60.0, 60.0))]


def find(shape: Any, texture: Any = None) -> Any:
    for obj in tabletop_scene():
        if obj.shape == shape and texture in (None, obj.texture):
            return obj
    return None


def match(view: Any) -> Any:
    if not isinstance(view, ObjectView):
        raise TypeError("match() takes an object from the prompt")
    return find(view.shape, view.texture)


def point(value: Any) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2 or not all(type(v) in (int, float) for v in value):
        raise ValueError(f"a point is two numbers, not {value!r}")
    return float(value[0]), float(value[1])


def pick_place(pick: Any, place: Any, rotation: Any = 0) -> None:
    point(pick)
    point(place)
    if type(rotation) not in (int, float) or not math.isfinite(rotation):
        raise ValueError("rotation is a number of degrees")


def sweep(start: Any, end: Any) -> None:
    point(start)
    point(end)


TABLETOP_VALUES = ("scene", "prompt", "table")
TABLETOP_FUNCTIONS = ("find", "match", "pick_place", "sweep")


def tabletop_api() -> Api:
    return Api(values={"scene": tabletop_scene(), "prompt": tabletop_prompt(), "table": {"width": 2048, "height": 1024}},
               functions={"find": find, "match": match, "pick_place": pick_place, "sweep": sweep},
               actions=frozenset({"pick_place", "sweep"}))


@pytest.fixture(scope="module")
def tabletop(llg: Any, bytes_tokenizer: Any) -> Checker:
    return checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS)


SANDBOX_VALUES = ("objects", "table", "corners", "answer")  # tests/policy/test_cap_sandbox.py's make_api()
SANDBOX_FUNCTIONS = ("pick_place", "sweep", "distance", "midpoint", "emit")


@pytest.fixture(scope="module")
def sandbox_names(llg: Any, bytes_tokenizer: Any) -> Checker:
    return checker(llg, bytes_tokenizer, SANDBOX_VALUES, SANDBOX_FUNCTIONS)


# ------------------------------------------------------------------------------------------ compiling


@pytest.mark.parametrize("options", [
    {}, {"comments": False}, {"max_depth": 0}, {"max_depth": 1, "max_lines": 5}, {"max_lines": 1},
    {"max_line_chars": 40}, {"max_depth": MAX_NESTING, "max_lines": 41},
], ids=str)
def test_the_grammar_compiles_without_warnings(llg: Any, bytes_tokenizer: Any, options: dict[str, Any]) -> None:
    grammar = program_grammar(TABLETOP_VALUES, TABLETOP_FUNCTIONS, **options)
    assert llg.LLMatcher.validate_grammar_with_warnings(grammar, bytes_tokenizer) == (False, [])


def test_a_grammar_without_api_functions_or_with_long_names_compiles(llg: Any, bytes_tokenizer: Any) -> None:
    long_name = "the_objects_of_the_current_scene_in_order"
    assert len(long_name) > NAME_CHARS
    plain = checker(llg, bytes_tokenizer, [long_name], [])
    assert plain.accepts(f"x = len({long_name})\n")
    assert not plain.accepts("x = " + "y" * (NAME_CHARS + 1) + "\n")
    assert not plain.accepts("pick_place(a, b)\n")


@pytest.mark.parametrize(("values", "functions", "options", "error"), [
    (["scene"], ["_private"], {}, ValueError),
    (["scene"], ["for"], {}, ValueError),
    (["len"], [], {}, ValueError),
    (["scene"], ["scene"], {}, ValueError),
    (["scène"], [], {}, ValueError),
    ("scene", [], {}, TypeError),
    (["scene"], [], {"max_depth": MAX_NESTING + 1}, ValueError),
    (["scene"], [], {"max_depth": -1}, ValueError),
    (["scene"], [], {"max_lines": 0}, ValueError),
    (["scene"], [], {"max_lines": 200}, ValueError),
    (["scene"], [], {"max_line_chars": 4}, ValueError),
])
def test_bad_arguments_are_refused(values: Any, functions: Any, options: dict[str, Any], error: type) -> None:
    with pytest.raises(error):
        program_grammar(values, functions, **options)


# -------------------------------------------------------------------------------------- good programs

GOOD = {
    "visual_manipulation": '''# The prompt asks to put the red block into the green bowl.
# Both are in the scene: find them by shape and texture.
block = find("block", "red")
bowl = find("bowl", "green")
pick_place(block.center, bowl.center)
''',
    "scene_understanding": '''target = find("pan")
for obj in scene:
    if obj.texture == "yellow" and obj.shape != "pan":
        pick_place(obj.center, target.center)
''',
    "rotate": '''heart = match(prompt[0])
pick_place(heart.center, heart.center, rotation=150)
''',
    "rearrange": '''for view in prompt:
    obj = match(view)
    if obj is not None:
        pick_place(obj.center, view.center)
''',
    "rearrange_then_restore": '''moved = []
for view in prompt:
    obj = match(view)
    if obj is None:
        continue
    pick_place(obj.center, view.center)
    moved += [(view.center, obj.center)]
for start, end in moved:
    pick_place(start, end)
''',
    "novel_adjective": '''# "bigger" means the larger area
a, b = scene[1], scene[2]
bigger = a if a.size[0] * a.size[1] > b.size[0] * b.size[1] else b
pick_place(bigger.center, find("bowl").center)
''',
    "novel_noun_with_offsets": '''dax = match(prompt[1])
bowl = find("bowl")
x, y = bowl.center
pick_place(dax.center, (x + bowl.size[0] / 4, y - 10), rotation=-30)
''',
    "twist_nested_if_in_for": '''for i, obj in enumerate(scene):
    if obj.shape == "block":
        if obj.texture == "red":
            pick_place(obj.center, [scene[0].center[0] + 20 * i, scene[0].center[1]])
        elif obj.texture == "yellow":
            pick_place(obj.center, find("pan").center, rotation=90)
        else:
            pass
''',
    "follow_order_with_a_table": '''order = {"heart": 0, "block": 1}
done = 0
for view in prompt:
    obj = match(view)
    if obj is None or obj.shape not in order:
        continue
    pick_place(obj.center, view.center)
    done += 1
    if done >= 2:
        break
''',
    "sweep_without_exceeding": '''
start = find("block", "yellow")
limit = table["height"] - 100
end_y = min(start.center[1] + 300, limit)
sweep(start.center, (start.center[0], end_y))
''',
    "same_texture_by_index": '''reds = []
for obj in scene:
    if obj.texture == "red":
        reds = reds + [obj]
for k in range(len(reds)):
    pick_place(reds[k].center, (100 + 80 * k, 900))
''',
    "pick_in_order_then_restore": '''first = match(prompt[0])
second = match(prompt[1])
home = first.center
pick_place(first.center, second.center)
pick_place(second.center, [first.center[0], first.center[1] + max(10, len(scene) * 2)])
pick_place(second.center, home)
''',
    "manipulate_old_neighbor_arithmetic": '''ref = scene[0]
near = None
best = 10 ** 9
for obj in scene[1:]:
    dx, dy = obj.center[0] - ref.center[0], obj.center[1] - ref.center[1]
    gap = abs(dx) + abs(dy)
    if gap < best:
        best, near = gap, obj
pick_place(near.center, ref.center)
''',
    "chained_and_augmented_assignment": '''x = y = 0
for obj in scene[::-1]:
    x += obj.center[0]
    y -= -obj.center[1]
count = len(scene)
centre = (x / count, y / count)
sweep(scene[-1].center, centre)
''',
    "dict_and_subscript_assignment": '''spots = {"red": [0, 0], "yellow": [0, 0]}
for obj in scene:
    if obj.texture in spots:
        spots[obj.texture][0] = obj.center[0]
        spots[obj.texture][1] = obj.center[1]
pick_place(spots["red"], spots["yellow"])
''',
}


@pytest.mark.parametrize("name", sorted(GOOD))
def test_typical_programs_are_accepted_and_run(tabletop: Checker, name: str) -> None:
    source = GOOD[name]
    assert tabletop.accepts(source), name
    outcome = run_program(source, tabletop_api())
    assert outcome.status == OK, (outcome.rule, outcome.line, outcome.message)


# The good programs of tests/policy/test_cap_sandbox.py's own tests, as written there.
SANDBOX_GOOD = [RED_PICKS, DICTS_AND_KEYWORDS, BUILTINS_LIKE_PYTHON, STATEMENTS_AND_EXPRESSIONS]


def as_program_text(source: str | bytes) -> str:
    """A corpus source as the grammar's text: decoded (a BOM is the file's, not the program's), newline-ended."""
    text = source.decode("utf-8-sig") if isinstance(source, bytes) else source
    return text if text.endswith("\n") else text + "\n"


@pytest.mark.parametrize("source", [*(case.source for case in CORPUS if case.status == OK), *SANDBOX_GOOD],
                         ids=[*(case.name for case in CORPUS if case.status == OK),
                              *(f"sandbox_good_{i}" for i in range(len(SANDBOX_GOOD)))])
def test_the_sandbox_corpus_programs_that_run_are_accepted(sandbox_names: Checker, source: str | bytes) -> None:
    text = as_program_text(source)
    assert sandbox_names.accepts(text)
    outcome = run_program(text, make_api())
    assert outcome.status == OK, (outcome.rule, outcome.message)


# ------------------------------------------------------------------------------------------ refused

REFUSED = {
    "import": "import os\n",
    "from_import": "from os import path\n",
    "while": "while True:\n    pass\n",
    "def": "def f():\n    pass\n",
    "lambda": "f = lambda: 1\n",
    "class": "class A:\n    pass\n",
    "dunder_attribute": "x = scene.__class__\n",
    "dunder_call": "__import__('os')\n",
    "dunder_name": "x = __builtins__\n",
    "private_name": "x = _secret\n",
    "private_field": "x = scene[0]._fields\n",
    "method_call": "xs = []\nxs.append(1)\n",
    "method_on_string": "x = 'a'.upper()\n",
    "call_of_call": "x = find(1)(2)\n",
    "fstring": "x = f'{scene}'\n",
    "list_comprehension": "x = [o for o in scene]\n",
    "generator": "x = sum(o.id for o in scene)\n",
    "dict_comprehension": "x = {o.id: o for o in scene}\n",
    "try": "try:\n    x = 1\nexcept Exception:\n    pass\n",
    "with": "with open('f') as f:\n    pass\n",
    "print": "print(1)\n",
    "unknown_function": "x = spin(1)\n",
    "open": "x = open('/etc/passwd')\n",
    "getattr": "x = getattr(scene, 'x')\n",
    "api_function_as_value": "f = pick_place\n",
    "builtin_as_value": "x = [len]\n",
    "rebind_builtin": "len = 3\n",
    "rebind_api_function": "for find in scene:\n    pass\n",
    "builtin_arity": "x = len(scene, 1)\n",
    "builtin_keyword": "x = sorted(scene, key=len)\n",
    "range_without_arguments": "x = range()\n",
    "starred_list": "x = [*scene]\n",
    "starred_call": "pick_place(*scene)\n",
    "starred_target": "a, *b = scene\n",
    "kwargs_unpacking": "pick_place(**table)\n",
    "walrus": "if (n := 10) > 5:\n    pass\n",
    "set": "x = {1, 2}\n",
    "delete": "del scene\n",
    "global": "global x\n",
    "assert": "assert False\n",
    "raise": "raise ValueError('x')\n",
    "return": "return 1\n",
    "yield": "x = yield\n",
    "await": "await scene\n",
    "match_statement": "match scene:\n    case 1:\n        pass\n",
    "annotation": "x: int = 1\n",
    "for_else": "for o in scene:\n    pass\nelse:\n    pass\n",
    "bytes": "x = b'abc'\n",
    "complex": "x = 1j\n",
    "ellipsis": "x = ...\n",
    "matmul": "x = a @ b\n",
    "tuple_slice": "x = scene[1:2, 3]\n",
    "break_outside_loop": "break\n",
    "continue_in_if_outside_loop": "if scene:\n    continue\n",
    "attribute_assignment": "scene[0].id = 5\n",
    "slice_assignment": "scene[0:2] = []\n",
    "list_target": "[a, b] = [1, 2]\n",
    "keyword_dunder": "pick_place(__x=1)\n",
    "keyword_private": "pick_place(a, b, _rotation=1)\n",
    "leading_zero": "x = 012\n",
    "long_integer": "x = " + "9" * 100 + "\n",
    "hex": "x = 0x1f\n",
    "raw_string": "x = r'\\d'\n",
    "triple_quoted": 'x = """a"""\n',
    "unknown_escape": "x = '\\x41'\n",
    "control_character": "x = 'a\tb'\n",
    "implicit_concatenation": "x = 'a' 'b'\n",
    "elif_without_if": "elif scene:\n    pass\n",
    "else_without_if": "x = 1\nelse:\n    pass\n",
    "empty_block": "if scene:\nx = 1\n",
    "two_space_indent": "if scene:\n  x = 1\n",
    "tab_indent": "if scene:\n\tx = 1\n",
    "over_indented": "x = 1\n    y = 2\n",
    "semicolon": "x = 1; y = 2\n",
    "line_continuation": "x = 1 + \\\n    2\n",
    "inline_comment": "x = 1  # one\n",
    "comment_after_code": "x = 1\n# done\n",
    "indented_comment": "for o in scene:\n    # each\n    pass\n",
    "only_comments": "# nothing to do\n",
    "empty": "",
    "no_final_newline": "x = 1",
    "header_without_block": "if scene:\n",
    "whitespace_line": "x = 1\n    \ny = 2\n",
    "bom": "\ufeffx = 1\n",
    "too_deep_blocks": "".join("    " * i + "if scene:\n" for i in range(4)) + "    " * 4 + "pass\n",
    "too_many_lines": "x = 0\n" * 41,
    "not_after_operator": "x = 1 + not scene\n",
    "comparison_then_not": "x = scene == not scene\n",
    "conditional_without_else": "x = 1 if scene\n",
    # the sandbox runs these (no effect); the grammar takes only API calls as expression statements
    "bare_name_statement": "scene\n",
    "bare_comparison_statement": "prompt != 1\n",
    "builtin_call_statement": "len(scene)\n",
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_outside_the_subset_is_refused(tabletop: Checker, name: str) -> None:
    assert not tabletop.accepts(REFUSED[name])


def test_a_grammar_refusal_of_the_subset_is_not_always_the_sandboxs() -> None:
    # the grammar is stricter in places (layout, bounds, one leading comment block); Python would accept these
    for name in ["too_deep_blocks", "too_many_lines", "inline_comment", "comment_after_code", "two_space_indent",
                 "no_final_newline"]:
        assert run_program(REFUSED[name], tabletop_api()).status == OK, name


# ------------------------------------------------------------------------------------------ bounds


def test_the_line_count_is_exact_and_the_last_line_allows_only_the_end(llg: Any, bytes_tokenizer: Any) -> None:
    small = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, max_lines=6)
    six = "# plan\n\nfor o in scene:\n    if o.id:\n        pass\nx = 1\n"
    assert small.accepts(six)
    assert not small.accepts(six + "y = 2\n")
    assert not small.accepts(six + "\n")
    matcher, taken, length = small.fed(six)
    assert taken == length
    assert allowed_tokens(matcher) == {EOS}  # decoding can only stop here
    # a header needs a line for its block
    assert not small.accepts("# plan\n\nx = 1\ny = 2\nz = 3\nif x:\n")


def allowed_tokens(matcher: Any) -> set[int]:
    mask = bytes(matcher.compute_bitmask())
    return {i for i in range(len(mask) * 8) if mask[i // 8] >> (i % 8) & 1}


def test_the_program_ends_with_its_newline(tabletop: Checker) -> None:
    matcher, taken, length = tabletop.fed("x = 1")
    assert taken == length and not matcher.is_accepting()
    matcher, _taken, _length = tabletop.fed("x = 1\n")
    assert matcher.is_accepting() and EOS in allowed_tokens(matcher)
    matcher, _taken, _length = tabletop.fed("for o in scene:\n")
    assert not matcher.is_accepting() and EOS not in allowed_tokens(matcher)


@pytest.mark.parametrize("max_depth", [0, 1, 2, 3])
def test_blocks_nest_at_most_max_depth(llg: Any, bytes_tokenizer: Any, max_depth: int) -> None:
    grammar = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, max_depth=max_depth, max_lines=8)

    def nested(levels: int, header: str) -> str:
        return "".join("    " * i + header + "\n" for i in range(levels)) + "    " * levels + "pass\n"

    for header in ["if scene:", "for o in scene:"]:
        assert grammar.accepts(nested(max_depth, header))
        assert not grammar.accepts(nested(max_depth + 1, header))


def test_comments_only_lead_and_count_as_lines(llg: Any, bytes_tokenizer: Any) -> None:
    plain = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, comments=False)
    assert plain.accepts("\nx = 1\n")
    assert not plain.accepts("# why\nx = 1\n")
    short = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, max_lines=3)
    assert short.accepts("# one\n# two\nx = 1\n")
    assert not short.accepts("# one\n# two\n# three\nx = 1\n")
    required = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, comments="required", max_lines=4)
    assert required.accepts("# why\nx = 1\n") and required.accepts("# one\n# two\n\nx = 1\n")
    assert not required.accepts("x = 1\n") and not required.accepts("\n# why\nx = 1\n")
    with pytest.raises(ValueError, match="comments"):
        program_grammar(TABLETOP_VALUES, TABLETOP_FUNCTIONS, comments="yes")
    ending = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, end_at_blank_line=True)
    assert ending.accepts("# a\n\nx = 1\ny = 2\n") and ending.accepts("x = 1\ny = 2\n\n")
    assert not ending.accepts("x = 1\n\ny = 2\n") and not ending.accepts("x = 1\n\n\n")
    assert not ending.accepts("if x:\n\n    y = 2\n")
    matcher, taken, length = ending.fed("x = 1\n\n")
    assert taken == length and matcher.is_stopped()  # nothing but the end may follow
    two = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, max_comments=2)
    assert two.accepts("# one\n\n# two\nx = 1\n") and not two.accepts("# one\n# two\n# three\nx = 1\n")


def test_max_line_chars_bounds_comments_and_strings(llg: Any, bytes_tokenizer: Any) -> None:
    grammar = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, max_line_chars=40)
    assert grammar.accepts("#" + "c" * 39 + "\nx = 1\n")
    assert not grammar.accepts("#" + "c" * 40 + "\nx = 1\n")
    assert grammar.accepts('x = "' + "s" * 40 + '"\n')
    assert not grammar.accepts('x = "' + "s" * 41 + '"\n')
    assert grammar.accepts("x = 'é ü \\n \\' \\\\ \u2028'\n")


@pytest.mark.parametrize("name", sorted(BUILTINS))
def test_builtins_take_the_sandboxs_arity(tabletop: Checker, name: str) -> None:
    fewest, most, keywords = BUILTIN_ARITY[name]
    args = ["1"] * fewest
    assert tabletop.accepts(f"x = {name}({', '.join(args)})\n")
    if fewest:
        assert not tabletop.accepts(f"x = {name}({', '.join(args[1:])})\n")
    if most is not None:
        assert tabletop.accepts(f"x = {name}({', '.join(['1'] * most)})\n")
        assert not tabletop.accepts(f"x = {name}({', '.join(['1'] * (most + 1))})\n")
    for keyword in keywords:
        assert tabletop.accepts(f"x = {name}({', '.join([*args, keyword + '=True'])})\n")
    assert not tabletop.accepts(f"x = {name}({', '.join([*args, 'key=1'])})\n")


# ------------------------------------------------------------------------------------------- depth


def ast_depth(source: str) -> int:
    """How deep statements and expressions nest, counted as the sandbox counts them."""
    deepest, stack = 0, [(ast.parse(source), 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, ast.stmt | ast.expr):
            depth += 1
            deepest = max(deepest, depth)
        stack.extend((child, depth) for child in ast.iter_child_nodes(node))
    return deepest


def tower(levels: int) -> str:
    """The deepest expression of `levels` levels: on each, LEVEL_OPERATORS - 1 unary minus, then a subscript
    whose slice (a node more) holds the next level; the last level ends in a simple index."""
    head = "-" * (LEVEL_OPERATORS - 1) + "a"
    return f"{head}[:" * (levels - 1) + f"{head}[0]" + "]" * (levels - 1)


CONTEXTS = {
    "top": "a = [0]\n{line}",
    "three_blocks": "a = [0]\nfor o in scene:\n    if o.id:\n        for p in scene:\n            {line}",
    "elif_chain": "a = [0]\nif a:\n    pass\n" + "elif a:\n    pass\n" * 8 + "elif a:\n    {line}",
    "elifs_in_blocks": "a = [0]\nfor o in scene:\n    if a:\n        pass\n    elif a:\n        if a:\n"
                       "            pass\n        elif a:\n            pass\n        elif a:\n            {line}",
    "late_line": "a = [0]\n" + "b = 1\n" * 30 + "if a:\n    pass\nelif a:\n    pass\nelif a:\n    {line}",
}


@pytest.mark.parametrize("context", sorted(CONTEXTS))
def test_the_deepest_line_the_grammar_allows_stays_within_the_sandboxs_depth(tabletop: Checker,
                                                                             context: str) -> None:
    template = CONTEXTS[context]
    accepted = [k for k in range(1, 8) if tabletop.accepts(template.format(line=f"x = {tower(k)}\n"))]
    assert accepted and accepted == list(range(1, max(accepted) + 1)), accepted
    deepest = template.format(line=f"x = {tower(max(accepted))}\n")
    depth = ast_depth(deepest)
    assert depth <= DEFAULT_LIMITS.max_depth
    outcome = run_program(deepest, tabletop_api())
    assert outcome.status != REJECTED, (outcome.rule, outcome.message)
    if context in ("top", "three_blocks"):  # no elif: the bound wastes less than one level
        assert depth > DEFAULT_LIMITS.max_depth - (LEVEL_OPERATORS + 1)
    # and a level is as full as allowed: one more operator on it is refused
    assert not tabletop.accepts(template.format(line=f"x = -{tower(1)}\n"))


def test_the_elif_count_is_exact_for_the_first_ones(tabletop: Checker) -> None:
    """An elif around a line costs it one depth; late in a long program, the bound from the line count alone
    (as many elifs as the lines could hold) would leave it fewer levels."""
    assert ELIFS_COUNTED >= 2
    chain = "a = [0]\n" + "b = 1\n" * 25 + "for o in scene:\n    for p in scene:\n        if a:\n            pass\n" \
        "        elif a:\n"
    line = "            x = {}\n"
    k = max(k for k in range(1, 8) if tabletop.accepts(chain + line.format(tower(k))))
    statement_depth = 5  # For, For, If, the elif's If (inside the first one's else), Assign
    assert ast_depth(chain + line.format(tower(k))) == statement_depth + 1 + (LEVEL_OPERATORS + 1) * k - 1
    assert k == (DEFAULT_LIMITS.max_depth - statement_depth) // (LEVEL_OPERATORS + 1)
    assert run_program(chain + line.format(tower(k)), tabletop_api()).status != REJECTED


# ------------------------------------------------------------------------------------------- masks

PIECES = [b"    ", b"        ", b" = ", b", ", b"):\n", b")\n", b":\n", b" in ", b"for ", b"if ", b" if ", b"elif ",
          b"else:\n", b".center", b"[0]", b"[1]", b"pick_place(", b"find(", b"match(", b"scene", b"obj", b"import",
          b"while", b"lambda", b"print(", b" == ", b" and ", b" not ", b" is not ", b"\n\n", b"# ", b" the", b"()",
          b".append(", b"__", b"x", b"= ", b" +", b"+ ", b"=="]


def test_masks_follow_multi_byte_tokens(llg: Any) -> None:
    vocabulary = ByteVocabulary(PIECES)
    tokenizer = llg.LLTokenizer(llg.TokenizerWrapper(vocabulary))
    grammar = Checker(llg, tokenizer, program_grammar(TABLETOP_VALUES, TABLETOP_FUNCTIONS))
    index = {piece: i for i, piece in enumerate(vocabulary.tokens)}
    start = allowed_tokens(grammar.matcher.deep_copy())
    assert index[b"print("] not in start  # `print` could start a name, but not a call
    for keyword in [b"import", b"while", b"lambda"]:  # nor these: `important = 1` is fine, `import x` is not
        matcher = grammar.matcher.deep_copy()
        assert index[keyword] in start and matcher.consume_token(index[keyword])
        assert ord(" ") not in allowed_tokens(matcher) and ord("s") in allowed_tokens(matcher)
    assert {index[b"for "], index[b"if "], index[b"scene"], index[b"pick_place("], index[b"# "]} <= start
    assert index[b"elif "] not in start and index[b"else:\n"] not in start and EOS not in start
    for source in [GOOD["twist_nested_if_in_for"], GOOD["rearrange_then_restore"], GOOD["visual_manipulation"]]:
        matcher = grammar.matcher.deep_copy()
        for token in vocabulary(source):
            assert token in allowed_tokens(matcher), (vocabulary.tokens[token], source)
            assert matcher.consume_token(token)
        assert matcher.is_accepting() and EOS in allowed_tokens(matcher)
    matcher = grammar.matcher.deep_copy()
    assert matcher.consume_tokens(vocabulary(b"obj = find(1)\nobj"))
    assert index[b".append("] not in allowed_tokens(matcher) and index[b".center"] in allowed_tokens(matcher)


# ---------------------------------------------------------------------------------- the property tests

PROPERTY = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])

# Programs of the subset within the grammar's bounds: names read are assigned in the prelude (or the API's),
# calls have the arity the sandbox checks, at most 3 expression levels and 5 operator tokens on each, 20 lines.
PRELUDE = 'a = 1\nb = 2.5\ns = "ab"\nxs = [1, 2, 3]\nd = {"k": 1}\no = scene[0]\np = (1, 2)\n'
READ = ["a", "b", "s", "xs", "d", "o", "p", "scene", "prompt", "table"]
WRITE = ["a", "b", "s", "xs", "d", "o", "p"]
SIMPLE = st.one_of(st.sampled_from(READ), st.sampled_from(["0", "1", "2.5", "1e3", "'x'", '"bowl"', "True", "None"]),
                   st.integers(0, 10 ** 6).map(str))
FIELDS = ["center", "size", "shape", "texture", "id"]
INFIX = ["+", "-", "*", "/", "//", "%", "**", "<<", ">>", "&", "|", "^", "==", "!=", "<", "<=", ">", ">=", "in",
         "not in", "is", "is not", "and", "or"]


def fmt(template: str, *parts: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.tuples(*parts).map(lambda values: template.format(*values))


def joined(items: st.SearchStrategy[str], low: int, high: int) -> st.SearchStrategy[str]:
    return st.lists(items, min_size=low, max_size=high).map(", ".join)


def calls(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """Calls with the arity the sandbox checks (the API functions' signatures above)."""
    one, two = inner, fmt("{}, {}", inner, inner)
    return st.one_of(
        fmt("{}({})", st.sampled_from(["len", "abs", "list", "str", "bool", "float", "int", "sum", "enumerate",
                                       "sorted", "min", "max", "zip", "round", "range"]), one),
        fmt("{}({})", st.sampled_from(["round", "range", "min", "max", "zip", "enumerate", "sum", "int"]), two),
        st.sampled_from(["list()", "int()", "str()", "range(1, 5, 2)", "sorted(xs, reverse=True)"]),
        fmt("find({})", one), fmt("find({}, texture={})", inner, inner), fmt("match({})", one),
        fmt("pick_place({})", two), fmt("pick_place({}, rotation={})", two, inner), fmt("sweep({})", two),
    )


def api_calls(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """Calls of the API's functions: the only expressions the grammar takes as statements."""
    one, two = inner, fmt("{}, {}", inner, inner)
    return st.one_of(fmt("find({})", one), fmt("find({}, texture={})", inner, inner), fmt("match({})", one),
                     fmt("pick_place({})", two), fmt("pick_place({}, rotation={})", two, inner), fmt("sweep({})", two))


def operand(inner: st.SearchStrategy[str] | None) -> st.SearchStrategy[str]:
    """One operand on a level: at most 2 operand tokens (trailers, a call or display), brackets holding `inner`
    (the next level) or, on the last level, simple atoms."""
    held = inner if inner is not None else SIMPLE
    choices = [
        SIMPLE,
        fmt("{}.{}", st.sampled_from(READ), st.sampled_from(FIELDS)),
        fmt("{}[{}]", st.sampled_from(READ), held),
        fmt("{}.{}[{}]", st.sampled_from(READ), st.sampled_from(FIELDS), held),
        calls(held),
        fmt("{}.center", calls(held)),
        fmt("[{}]", joined(held, 1, 3)), st.just("[]"), st.just("()"), st.just("{}"),
        fmt("({},)", held), fmt("({}, {})", held, held), fmt("{{{}: {}}}", held, held),
    ]
    if inner is not None:
        choices += [fmt("({})", inner), fmt("{}[{}:{}]", st.sampled_from(READ), inner, inner),
                    fmt("{}[::{}]", st.sampled_from(READ), inner)]
    return st.one_of(*choices)


def expression(levels: int) -> st.SearchStrategy[str]:
    """A level: an optional `not` or unary minus, up to 3 operands joined by infix operators, or a conditional
    of single operands: at most 3 chain tokens and 2 operand tokens (LEVEL_OPERATORS is 6)."""
    inner = expression(levels - 1) if levels > 1 else None
    term = operand(inner)
    chain = st.tuples(st.sampled_from(["", "not ", "-"]), term,
                      st.lists(st.tuples(st.sampled_from(INFIX), term), max_size=2)).map(
        lambda t: t[0] + t[1] + "".join(f" {op} {rhs}" for op, rhs in t[2]))
    return st.one_of(chain, chain, fmt("{} if {} else {}", term, term, term))


LINE_EXPRESSION = expression(3)
SIMPLE_STATEMENTS = st.one_of(
    fmt("{} = {}", st.sampled_from(WRITE), LINE_EXPRESSION),
    fmt("{} = {} = {}", st.sampled_from(WRITE), st.sampled_from(WRITE), LINE_EXPRESSION),
    fmt("{} {}= {}", st.sampled_from(WRITE), st.sampled_from(["+", "-", "*", "/", "//", "%", "**", "|", "&"]),
        LINE_EXPRESSION),
    fmt("{}[{}] = {}", st.sampled_from(["xs", "d"]), expression(2), LINE_EXPRESSION),
    fmt("d[{}] += {}", expression(2), LINE_EXPRESSION),
    fmt("a, b = {}, {}", expression(2), expression(2)),
    fmt("(a, b), s = {}", LINE_EXPRESSION),
    api_calls(expression(2)),
    st.just("pass"),
)
LOOP_HEADERS = st.one_of(
    fmt("for {} in {}:", st.sampled_from(["o", "a", "_"]), st.sampled_from(["scene", "prompt", "xs", "range(3)", "s"])),
    st.sampled_from(["for a, o in enumerate(scene):", "for (a, b), o in zip(enumerate(xs), scene):"]),
    fmt("for o in {}:", LINE_EXPRESSION),
)


def block(depth: int, in_loop: bool) -> st.SearchStrategy[list[str]]:
    """The lines of a block (at least one statement), indented relative to it."""
    choices: list[st.SearchStrategy[list[str]]] = [SIMPLE_STATEMENTS.map(lambda line: [line])] * 3
    if in_loop:
        choices.append(st.sampled_from(["break", "continue"]).map(lambda line: [line]))
    if depth > 0:
        body, loop_body = block(depth - 1, in_loop), block(depth - 1, True)
        choices.append(st.tuples(LINE_EXPRESSION, body, st.lists(st.tuples(LINE_EXPRESSION, body), max_size=2),
                                 st.one_of(st.none(), body)).map(conditional))
        choices.append(st.tuples(LOOP_HEADERS, loop_body).map(lambda t: [t[0], *indented(t[1])]))
    return st.lists(st.one_of(choices), min_size=1, max_size=3).map(lambda parts: [x for p in parts for x in p])


def indented(lines: list[str]) -> list[str]:
    return ["    " + line for line in lines]


def conditional(parts: tuple[str, list[str], list[tuple[str, list[str]]], list[str] | None]) -> list[str]:
    test, body, elifs, orelse = parts
    lines = [f"if {test}:", *indented(body)]
    for condition, branch in elifs:
        lines += [f"elif {condition}:", *indented(branch)]
    if orelse is not None:
        lines += ["else:", *indented(orelse)]
    return lines


SUBSET_PROGRAMS = st.tuples(st.booleans(), block(3, False)).filter(lambda t: len(t[1]) <= 13).map(
    lambda t: ("# a plan\n" if t[0] else "") + PRELUDE + "\n".join(t[1]) + "\n")


@PROPERTY
@given(source=SUBSET_PROGRAMS)
def test_programs_of_the_subset_are_accepted_and_never_rejected(tabletop: Checker, source: str) -> None:
    assert tabletop.accepts(source), source
    outcome = run_program(source, tabletop_api(), RUN_LIMITS)
    event(f"{outcome.status} {outcome.rule or ''}".strip())
    assert outcome.status in (OK, ERROR), (outcome.rule, outcome.line, outcome.message, source)


def left_to_the_sandbox(outcome: ProgramOutcome) -> bool:
    return outcome.rule in LEFT_TO_THE_SANDBOX or (outcome.rule == "syntax" and "repeated" in outcome.message)


@PROPERTY
@given(source=st.one_of(PROGRAMS, TEXTS))
def test_what_the_grammar_accepts_of_the_sandbox_fuzz_is_never_rejected(sandbox_names: Checker,
                                                                         source: str | bytes) -> None:
    if not sandbox_names.accepts(source):
        event("refused by the grammar")
        return
    outcome = run_program(source, make_api(), RUN_LIMITS)
    event(f"accepted: {outcome.status}")
    assert outcome.status != REJECTED or left_to_the_sandbox(outcome), (outcome.rule, outcome.message, source)


CLOSING = frozenset(b")]}\n'\"")


def random_walk(grammar: Checker, rng: random.Random, stop: float = 0.08, close: float = 0.2) -> bytes | None:
    """A program of the grammar's own choosing: a random allowed byte at every step (closing brackets and
    newlines favoured, so that most walks end soon), until the end is allowed and chosen; None past 3000 bytes."""
    matcher, out = grammar.matcher.deep_copy(), bytearray()
    while len(out) < 3000:
        allowed = allowed_tokens(matcher)
        if EOS in allowed and (len(allowed) == 1 or rng.random() < stop):
            return bytes(out)
        choices = sorted(allowed - {EOS})
        closing = [byte for byte in choices if byte in CLOSING]
        byte = rng.choice(closing) if closing and rng.random() < close else rng.choice(choices)
        assert matcher.consume_token(byte), matcher.get_error()[:300]
        out.append(byte)
    return None


def names_assigned_first(source: str, values: Sequence[str]) -> str:
    """`source` with `name = 0` put before it for every name it reads but neither assigns nor gets from the API
    (the one context the grammar leaves to the sandbox), so that any other rejection shows."""
    tree = ast.parse(source)  # whatever the grammar accepts is Python
    names = [node for node in ast.walk(tree) if isinstance(node, ast.Name)]
    stored = {node.id for node in names if isinstance(node.ctx, ast.Store)}
    return "".join(f"{name} = 0\n" for name in sorted({node.id for node in names} - stored - set(values))) + source


@settings(PROPERTY, max_examples=100)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_random_programs_of_the_grammar_are_python_and_never_rejected(sandbox_names: Checker, seed: int) -> None:
    program = random_walk(sandbox_names, random.Random(seed))
    assume(program is not None)
    assert program is not None
    source = names_assigned_first(program.decode(), SANDBOX_VALUES)
    outcome = run_program(source, make_api(), RUN_LIMITS)
    event(f"{outcome.status} {outcome.rule or ''}".strip())
    assert outcome.status != REJECTED or left_to_the_sandbox(outcome), (outcome.rule, outcome.message, source)


def test_what_the_grammar_accepts_of_the_corpus_is_never_rejected(sandbox_names: Checker) -> None:
    accepted = [text for text in (as_program_text(case.source) for case in CORPUS if isinstance(case.source, str))
                if sandbox_names.accepts(text)]
    assert len(accepted) >= 15
    for text in accepted:
        outcome = run_program(text, make_api(), RUN_LIMITS)
        assert outcome.status != REJECTED or left_to_the_sandbox(outcome), (outcome.rule, text)


def test_the_strictness_leaves_only_context_to_the_sandbox(sandbox_names: Checker) -> None:
    # what the grammar lets through and the sandbox still rejects needs context the grammar does not keep
    for source, rule in [("x = secret + 1\n", "unknown_name"), ("pick_place((0, 0))\n", "api_args"),
                         ("pick_place(from_xy=(0, 0), from_xy=(1, 1), to_xy=(2, 2))\n", "syntax")]:
        assert sandbox_names.accepts(source)
        outcome = run_program(source, make_api())
        assert outcome.status == REJECTED and outcome.rule == rule and left_to_the_sandbox(outcome)


def test_what_the_sandbox_rejects_in_its_corpus_the_grammar_refuses(sandbox_names: Checker) -> None:
    for case in CORPUS:
        if case.status != REJECTED or case.rule in LEFT_TO_THE_SANDBOX or case.name == "repeated_keyword":
            continue
        source = case.source.replace("{tmp}", "/tmp") if isinstance(case.source, str) else case.source
        text = source if isinstance(source, bytes) else as_program_text(source)
        assert not sandbox_names.accepts(text), case.name


def test_the_limits_the_grammar_follows_are_the_sandboxs(llg: Any, bytes_tokenizer: Any) -> None:
    shallow = Limits(max_depth=24, max_int_bits=16)
    grammar = checker(llg, bytes_tokenizer, TABLETOP_VALUES, TABLETOP_FUNCTIONS, max_depth=1, max_lines=4,
                      limits=shallow)
    assert grammar.accepts("x = 9999\n") and not grammar.accepts("x = 10000\n")  # digits within 16 bits
    k = max(k for k in range(1, 8) if grammar.accepts(f"a = [0]\nx = {tower(k)}\n"))
    assert ast_depth(f"a = [0]\nx = {tower(k)}\n") <= 24
    assert run_program(f"a = [0]\nx = {tower(k)}\n", tabletop_api(), shallow).status != REJECTED
