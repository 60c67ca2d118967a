"""An llguidance Lark grammar for programs of the sandbox's Python subset, bounded so that decoding always ends."""

from __future__ import annotations

import keyword
from collections.abc import Callable, Sequence

from nlap_local.policy.cap.sandbox import BUILTIN_ARITY, BUILTINS, DEFAULT_LIMITS, Limits

INDENT = "    "
LEVEL_OPERATORS = 8  # operator tokens in one expression level (brackets cut levels): it nests <= 9 deep
ITEMS = 16  # elements of one list/tuple/dict display or tuple target, arguments (positional, keyword) of a call
TARGETS = 3  # `a = b = c = value`
NAME_CHARS = 32  # longest identifier the program may make up (an API name may be longer)
DIGITS = 20  # digits of a fraction (and of an integer, if max_int_bits allows as many)
ELIFS_COUNTED = 2  # elif lines counted exactly below this; from then on the depth bound uses the line count
MAX_NESTING = 3  # deeper blocks make the grammar too large: 3 ** depth block stacks per line count and elif count
MIN_LEVELS = 2  # every line allows at least a call with arguments, `f(x)`

# Kinds of open block on the line machine's stack: an if/elif chain that may continue, an else, a for.
_IF, _ELSE, _FOR = "i", "e", "f"
# Operators as lexemes with their spaces: a mask computation pays for every lexeme that ends inside a token.
_SYMBOLS = ["+", "-", "*", "**", "/", "//", "%", "<<", ">>", "&", "|", "^", "==", "!=", "<", "<=", ">", ">="]
_REGEX_SPECIAL = frozenset("\\.+*?()|[]{}^$/-&~#")
_AUGMENTED = ["+=", "-=", "*=", "/=", "//=", "%=", "**=", "<<=", ">>=", "&=", "|=", "^="]


def program_grammar(
    values: Sequence[str],
    functions: Sequence[str],
    *,
    max_depth: int = 3,
    max_lines: int = 40,
    max_line_chars: int = 160,
    comments: bool | str = True,
    max_comments: int | None = None,
    end_at_blank_line: bool = False,
    limits: Limits = DEFAULT_LIMITS,
) -> str:
    """The Lark grammar (llguidance's dialect) of the programs a model may write against an API.

    Only `functions` and the sandbox's builtins (each with its arity) can be called, and they never appear as
    values or targets; any other identifier may be read or assigned (the sandbox still checks that a name read
    is an API value or assigned somewhere). `values` only need to be legal names; one longer than NAME_CHARS
    stays writable. Blocks nest at most `max_depth` deep, 4 spaces a level, each holding a statement. The whole
    output (a leading block of `#` comment lines: optional when `comments` is True, at least one line when it
    is "required", none when False; at most `max_comments` of them when given; blank lines; statements) is at
    most `max_lines` lines, each ending in a newline; `max_line_chars` bounds a comment line and a string
    literal. With `end_at_blank_line` a blank line after the first statement ends the program (a model that
    would go on writing after its program has no other way to stop); otherwise blank lines may come anywhere.
    The layout is fixed, close to black's: `x = 1`, `f(a, b=1)`, `{"k": v}`, `xs[1:]`, an operator spaced on
    both sides or on neither, no spaces inside brackets, none at a line's end. Every repetition is bounded and
    every nesting costs depth, so the language is finite and decoding ends; statements and expressions never
    nest deeper than `limits.max_depth`, the sandbox's bound."""
    return _Builder(values, functions, max_depth, max_lines, max_line_chars, comments, limits,
                    max_lines if max_comments is None else max_comments, end_at_blank_line).grammar()


def _public(name: object) -> bool:
    return (isinstance(name, str) and name.isidentifier() and name.isascii() and not keyword.iskeyword(name)
            and not name.startswith("_"))


def _literal(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _regex_alternatives(words: Sequence[str]) -> str:
    """The words as one regex alternation, for inside /.../ (its metacharacters and the slash escaped)."""
    return "(" + "|".join("".join(f"\\{c}" if c in _REGEX_SPECIAL else c for c in word) for word in words) + ")"


def _repeat(body: str, low: int, high: int) -> str:
    """`body` repeated low..high times in Lark (llguidance expands a range into O(log n) rules)."""
    if high <= 0:
        return ""
    if low == high == 1:
        return body
    if (low, high) == (0, 1):
        return f"({body})?"
    return f"({body}){{{low}}}" if low == high else f"({body}){{{low},{high}}}"


def _alternatives(*parts: str | None) -> str:
    return " | ".join(part for part in parts if part)


def _sequence(item: str, low: int, high: int) -> str:
    """`item` low..high times (low >= 1), comma-separated."""
    return " ".join(filter(None, [item, _repeat(f"COMMA {item}", low - 1, high - 1)]))


class _Builder:
    """Writes the rules, each the first time it is asked for.

    Depth. The sandbox rejects a program whose statements and expressions (ast.stmt and ast.expr nodes) nest
    deeper than limits.max_depth. A statement at indentation level L sits L + 1 deep, one more for every elif of
    a chain around it (an elif is an If in the previous branch's else). An expression is cut into levels at its
    brackets: what a call, a display with items, an index or slice, or a parenthesized expression holds is on
    the next level, except that on the last level a call, display or index may hold simple atoms (names,
    constants, strings). Within a level the operands are atoms with trailers, and every node above them comes
    from a chain token (binary or comparison operator, and/or/not, unary operator, the `if` of a conditional,
    the comma of a bare tuple), every node inside one from an operand token (a trailer's `.` or `[`, a call or
    display with items). A path down a level passes some of the c chain tokens and then the tokens of one
    operand, at most m; unary operators count as chain tokens because Python hoists them above a `**` chain
    (`-a ** b.c` is -(a ** b.c)). So a level with c + m <= LEVEL_OPERATORS nests at most LEVEL_OPERATORS + 1
    deep, the next level starting at most one below, and a line gets (limits.max_depth - its statement's depth)
    // (LEVEL_OPERATORS + 1) levels. The counts run left to right through a right-linear machine per level, so
    the parser never holds a hypothesis per possible depth (a depth per node made Earley rows of thousands of
    items inside nested brackets).

    Lines. The blocks are a finite-state machine over lines: a state is the stack of open blocks (kinds
    _IF/_ELSE/_FOR), the lines left, and the elif lines so far (exact below ELIFS_COUNTED; from then on the
    elifs around a line are bounded by what the lines before it could hold); each line's rule names the state
    after it, so the line bound, the indentation, elif/else placement and break/continue only in a loop are
    exact.

    Lexemes. Operators carry their spaces (one spacing: `x = 1`, `f(a, b=1)`, `a + b` or `a+b`), a comment line
    its newline, and alternatives share lexeme classes: computing a mask, llguidance runs the parser again
    wherever a lexeme ends inside a vocabulary token, so few lexemes per token and small Earley rows keep masks
    cheap (with a 150k-token vocabulary, at most about 30k Earley items of the default 50k per mask)."""

    def __init__(self, values: Sequence[str], functions: Sequence[str], max_depth: int, max_lines: int,
                 max_line_chars: int, comments: bool | str, limits: Limits, max_comments: int,
                 end_at_blank_line: bool) -> None:
        if isinstance(values, str) or isinstance(functions, str):
            raise TypeError("values and functions are sequences of names, not one string")
        for name in [*values, *functions]:
            if not _public(name):
                raise ValueError(f"API name {name!r} must be a public ASCII identifier")
            if name in BUILTINS:
                raise ValueError(f"API name {name!r} shadows an allowed builtin")
        if both := set(values) & set(functions):
            raise ValueError(f"API names both values and functions: {sorted(both)}")
        if not 0 <= max_depth <= MAX_NESTING:
            raise ValueError(f"max_depth must be 0 to {MAX_NESTING}, got {max_depth}")
        if comments not in (True, False, "required"):
            raise ValueError(f"comments must be True, False or 'required', got {comments!r}")
        if max_comments < (comments == "required"):
            raise ValueError(f"max_comments must be at least 1 when comments are required, got {max_comments}")
        if max_lines < 1 + (comments == "required"):
            raise ValueError(f"max_lines must be at least {1 + (comments == 'required')}, got {max_lines}")
        if max_line_chars < 16:
            raise ValueError(f"max_line_chars must be at least 16, got {max_line_chars}")
        self.values, self.functions = sorted(set(values)), sorted(set(functions))
        self.max_depth, self.max_lines, self.comments = max_depth, max_lines, comments
        self.max_comments, self.end_at_blank_line = max_comments, end_at_blank_line
        self.limits = limits
        self.string_chars = min(max_line_chars, limits.max_sequence)
        self.comment_chars = max_line_chars - 1
        # the most decimal digits an integer literal may have and stay within max_int_bits
        self.int_digits = min(DIGITS, len(str(2 ** limits.max_int_bits)) - 1)
        if self.levels(max_depth, max_lines - 1, ELIFS_COUNTED if max_depth else 0) < MIN_LEVELS:
            raise ValueError(f"max_lines={max_lines} with max_depth={max_depth} leaves a late line too little "
                             f"expression depth under limits.max_depth={limits.max_depth}; allow fewer lines")
        self.rules: dict[str, str] = {}

    def rule(self, name: str, build: Callable[[], str]) -> str:
        if name not in self.rules:
            self.rules[name] = ""  # a placeholder keeps the order of first use (rules only use shallower ones)
            self.rules[name] = build()
        return name

    def levels(self, level: int, before: int, elifs: int) -> int:
        """The expression levels of a line at indentation `level`, `before` lines into the output, after
        `elifs` elif lines (this one included). Each elif around the line needs its own line and one of the
        branch before it, and each block around it a header line: `before` lines hold at most
        (before - level) // 2 enclosing elifs."""
        around = max(0, (before - level) // 2)
        if elifs < ELIFS_COUNTED:
            around = min(around, elifs)
        return (self.limits.max_depth - (level + 1) - around) // (LEVEL_OPERATORS + 1)

    # -- terminals

    def terminals(self) -> list[str]:
        reserved = sorted({*keyword.kwlist, *BUILTINS, *self.functions})
        long_names = [name for name in self.values if len(name) > NAME_CHARS]
        made_up = f"/[a-zA-Z][a-zA-Z0-9_]{{0,{NAME_CHARS - 1}}}/"
        names = " | ".join([made_up, *map(_literal, long_names)])
        chars = r"""([^"\\\x00-\x1f\x7f]|\\["'\\nt])"""
        single = chars.replace('[^"', "[^'")
        integer = f"(0|[1-9][0-9]{{0,{self.int_digits - 1}}})" if self.int_digits else "0"
        lines = [
            'NL: "\\n"',
            'HEADER_END: ":\\n"',
            f"NAME: ({names}) & ~({' | '.join(map(_literal, reserved))})",
            f"ATTR: {made_up} & ~({' | '.join(map(_literal, keyword.kwlist))})",
            f'CONSTANT: /{integer}(\\.[0-9]{{1,{DIGITS}}})?([eE][-+]?[0-9]{{1,3}})?/ | "True" | "False" | "None"',
            f'STRING: /"{chars}{{0,{self.string_chars}}}"/ | /\'{single}{{0,{self.string_chars}}}\'/',
            # few lexeme classes, so that the parser holds few items: binary and comparison operators (spaced on
            # both sides or neither), `in`, `not in`; `is not` is IS then NOT, since as one lexeme it would lose
            # `x is n` (the lexer keeps no second candidate: after " is n" only " is not " was still possible)
            f"INFIX: /{_regex_alternatives(_SYMBOLS)}| {_regex_alternatives(_SYMBOLS)} / | "
            '" in " | " not in "',
            'IS: " is "',
            'BOOLEAN: " and " | " or "',
            'IN: " in "',
            'IF: " if "',
            'ELSE: " else "',
            f"AUGMENTED: / {_regex_alternatives(_AUGMENTED)} /",
            'ASSIGN: " = "',
            'KEYWORD: "="',
            'COMMA: ", "',
            'COLON: ": "',
            'UNARY: "-" | "+" | "~"',
            'NOT: "not "',
        ]
        if self.comments:
            # the newline inside the lexeme: a token's "\n" then ends only one lexeme, which keeps masks cheap
            lines.append(f"COMMENT: /#[^\\x00-\\x1f\\x7f]{{0,{self.comment_chars}}}\\n/")
        for level in range(1, self.max_depth + 1):
            lines.append(f"IND{level}: {_literal(INDENT * level)}")
        for index, (group, _arity) in enumerate(self.builtin_groups()):
            lines.append(f"FN{index}: {' | '.join(map(_literal, group))}")
        if self.functions:
            lines.append(f"API: {' | '.join(map(_literal, self.functions))}")
        return lines

    def builtin_groups(self) -> list[tuple[list[str], tuple[int, int | None, frozenset[str]]]]:
        """The builtins grouped by arity (fewest positional arguments, most, keywords), in a stable order."""
        groups: dict[tuple[int, int | None, frozenset[str]], list[str]] = {}
        for name in sorted(BUILTINS):
            groups.setdefault(BUILTIN_ARITY[name], []).append(name)
        return sorted(((group, arity) for arity, group in groups.items()), key=lambda item: item[0])

    # -- expressions: level n (n - 1 more levels below it) is a right-linear machine over lexemes. A state
    # carries c, the chain tokens so far (binary and comparison operators, and/or/not, unary operators, the `if`
    # of a conditional); m, the most operand tokens (trailers, and a call or display with items) any operand
    # had so far; for the operand being read, its tokens so far (r); and whether an `if` waits for its `else`
    # (w). A level keeps c + m <= LEVEL_OPERATORS.

    def test(self, n: int) -> str:
        """An expression on level n."""
        return self.operand(n, 0, 0, False, negation=True)

    def _fits(self, c: int, m: int) -> bool:
        return c + m <= LEVEL_OPERATORS

    def operand(self, n: int, c: int, m: int, w: bool, negation: bool) -> str:
        """Where an operand starts: prefix operators (`not` only where a boolean operand may start), an atom."""
        def build() -> str:
            parts = []
            if self._fits(c + 1, m):
                if negation:
                    parts.append(f"NOT {self.operand(n, c + 1, m, w, negation=True)}")
                parts.append(f"UNARY {self.operand(n, c + 1, m, w, negation=False)}")
            if self._fits(c, max(m, 1)):
                parts.append(f"{self.holder(n)} {self.after_atom(n, c, max(m, 1), 1, w)}")
            parts.append(f"{self.trailed_atom(n)} {self.after_atom(n, c, m, 0, w)}")
            parts.append(f"CONSTANT {self.after_operand(n, c, m, w)}")
            return _alternatives(*parts)
        return self.rule(f"{'e' if negation else 'f'}{n}_{c}_{m}{'w' if w else ''}", build)

    def after_atom(self, n: int, c: int, m: int, r: int, w: bool) -> str:
        """After an atom that may take trailers (`.field`, `[index]`, `[lo:hi:step]`), r of them so far."""
        def build() -> str:
            parts = []
            if self._fits(c, max(m, r + 1)):
                parts.append(f"{self.trailer(n)} {self.after_atom(n, c, max(m, r + 1), r + 1, w)}")
            parts.append(self.after_operand(n, c, m, w))
            return _alternatives(*parts)
        return self.rule(f"a{n}_{c}_{m}_{r}{'w' if w else ''}", build)

    def after_operand(self, n: int, c: int, m: int, w: bool) -> str:
        """After a complete operand: an infix operator and the next operand, `if`/`else`, or the end."""
        def build() -> str:
            parts = []
            if self._fits(c + 1, m):
                follow = self.operand(n, c + 1, m, w, negation=False)
                boolean = self.operand(n, c + 1, m, w, negation=True)
                parts += [f"INFIX {follow}", f"IS {follow}", f"IS NOT {follow}", f"BOOLEAN {boolean}"]
                if not w:
                    parts.append(f"IF {self.operand(n, c + 1, m, True, negation=True)}")
            parts.append(f"ELSE {self.operand(n, c, m, False, negation=True)}" if w else '""')
            return _alternatives(*parts)
        return self.rule(f"b{n}_{c}_{m}{'w' if w else ''}", build)

    def simple(self) -> str:
        """An atom with no children: where it hangs below a node counted on its level, it adds no level."""
        return self.rule("simple", lambda: 'NAME | "_" | CONSTANT | STRING')

    def item(self, n: int) -> str:
        """What a display or call on level n holds: an expression on the next level, or on the last level a
        simple atom."""
        return self.test(n - 1) if n >= 2 else self.simple()

    def trailed_atom(self, n: int) -> str:
        """The leaf atoms that may take a trailer (not numbers: `1.x` would lex as a float), and on levels
        above the last a parenthesized expression, its inside one level down (Python makes no node for it)."""
        def build() -> str:
            parts = ["NAME", '"_"', "STRING"]
            paren = '")"' if n < 2 else self.rule(f"pe{n}", lambda: f'")" | {self.test(n - 1)} ")"')
            parts += [f'"(" {paren}', '"[" "]"', '"{" "}"']
            return _alternatives(*parts)
        return self.rule(f"ta{n}", build)

    def holder(self, n: int) -> str:
        """A display with items or a call: counted as an operator of its level, so that a simple atom inside it
        stays within the level's depth; anything else inside is on the next level. One alternative per
        opening bracket and callee group: the parser predicts every alternative wherever an operand may start."""
        def build() -> str:
            item = self.item(n)
            pair = self.rule(f"kv{n}", lambda: f"{item} COLON {item}")
            tuple_ = self.rule(f"tu{n}", lambda: f'{item} ("," ")" | {_repeat(f"COMMA {item}", 1, ITEMS - 1)} ")")')
            parts = [f'"(" {tuple_}', f'"[" {_sequence(item, 1, ITEMS)} "]"', f'"{{" {_sequence(pair, 1, ITEMS)} "}}"']
            for index, (_group, (fewest, most, keywords)) in enumerate(self.builtin_groups()):
                arguments = self.arguments(n, fewest, most, keywords)
                parts.append(f'FN{index} "(" {arguments}{"?" if fewest == 0 else ""} ")"')
            if self.functions:
                parts.append(f'API "(" {self.arguments(n, 0, None, None)}? ")"')
            return _alternatives(*parts)
        return self.rule(f"ho{n}", build)

    def trailer(self, n: int) -> str:
        """`.field`, `[index]` or `[lo:hi:step]`. The Subscript counts as an operator of this level, so a bare
        atom as its index (`[0]`, `[i]`) stays within this level's depth; any other index or slice is on the
        next level (which also covers the bare atoms where there is one)."""
        def build() -> str:
            if n < 2:
                return '"." ATTR | "[" (NAME | "_" | CONSTANT | STRING) "]"'
            item = self.test(n - 1)
            # a Slice node hangs below its Subscript like an index would, its parts one deeper
            index = self.rule(f"ix{n - 1}", lambda: f'{item} | {item}? ":" {item}? (":" {item}?)?')
            return f'"." ATTR | "[" {index} "]"'
        return self.rule(f"tr{n}", build)

    def arguments(self, n: int, fewest: int, most: int | None, keywords: frozenset[str] | None) -> str:
        """One argument or more of a call on level n: `fewest` to `most` (None: ITEMS) positional ones, then the
        keywords (None: any name, several; the sandbox finds a repeated one) in a fixed order, each optional."""
        key = "any" if keywords is None else "_".join(sorted(keywords)) or "none"
        name = f"args{n}_{fewest}_{'n' if most is None else most}_{key}"

        def build() -> str:
            value = self.item(n)
            most_n = ITEMS if most is None else most
            if keywords is None:
                named = self.rule(f"kw{n}", lambda: f"NAME KEYWORD {value}")
                tail = _repeat(f"COMMA {named}", 0, ITEMS)
                kw_only = _sequence(named, 1, ITEMS)
            else:
                named_list = [f"{_literal(k)} KEYWORD {value}" for k in sorted(keywords)]
                tail = " ".join(f"(COMMA {k})?" for k in named_list)
                kw_only = _alternatives(*(" ".join([named_list[i], *(f"(COMMA {k})?" for k in named_list[i + 1:])])
                                          for i in range(len(named_list))))
            parts = []
            if most_n >= 1:
                parts.append(" ".join(filter(None, [_sequence(value, max(fewest, 1), most_n), tail])))
            if fewest == 0 and kw_only:
                parts.append(kw_only)
            return _alternatives(*(f"({part})" for part in parts))
        return self.rule(name, build)

    # -- statements, on a line of n expression levels (n >= MIN_LEVELS)

    def target(self, n: int) -> str:
        """A name, `e[i]` (no slice), or a parenthesized tuple of names and tuples (as in a for)."""
        def build() -> str:
            parts = ['NAME | "_"']
            if n >= 2:
                parts.append(self.subscript_target(n))
                parts.append(f'"(" {_sequence(self.for_target(n - 1), 2, ITEMS)} ")"')
            return _alternatives(*parts)
        return self.rule(f"tg{n}", build)

    def subscript_target(self, n: int) -> str:
        """`e[i]` as a target: an atom, trailers, then an index (never a slice), LEVEL_OPERATORS of them at most."""
        return self.rule(f"st{n}", lambda: " ".join(filter(None, [
            self.trailed_atom(n), _repeat(self.trailer(n), 0, LEVEL_OPERATORS - 1), f'"[" {self.test(n - 1)} "]"'])))

    def simple_statement(self, n: int) -> str:
        """A call of an API function, pass, an assignment (chained, to tuples of names, of a bare tuple) or an
        augmented assignment. The sandbox also runs any other expression as a statement, which has no effect:
        left out, a model cannot fill lines with them. Subscripts inside a tuple target (`a[0], b = ...`, which
        the sandbox allows) are left out too: they would double what the parser predicts at every line start."""
        def build() -> str:
            value = self.test(n)
            call = f'API "(" {self.arguments(n, 0, None, None)}? ")"' if self.functions else None
            lhs = self.rule(f"lhs{n}", lambda: _alternatives(
                self.target(n), _sequence(self.for_target(n - 1), 2, ITEMS)))
            # a bare tuple's comma makes a Tuple node: its items stay on this level, one operator spent
            element = self.operand(n, 1, 0, False, negation=True)
            rhs = self.rule(f"rhs{n}", lambda: _alternatives(value, _sequence(element, 2, ITEMS)))
            return _alternatives(call, '"pass"', f"{_repeat(f'{lhs} ASSIGN', 1, TARGETS)} {rhs}",
                                 f'(NAME | "_" | {self.subscript_target(n)}) AUGMENTED {value}')
        return self.rule(f"sm{n}", build)

    def for_target(self, n: int) -> str:
        def build() -> str:
            parts = ['NAME | "_"']
            if n >= 2:
                parts.append(f'"(" {_sequence(self.for_target(n - 1), 2, ITEMS)} ")"')
            return _alternatives(*parts)
        return self.rule(f"ft{n}", build)

    def indent(self, level: int) -> str:
        return f"IND{level} " if level else ""

    def line(self, level: int, loop: bool, n: int) -> str:
        jumps = ' | "break" | "continue"' if loop else ""
        return self.rule(f"ln{level}{'l' if loop else ''}_{n}",
                         lambda: f"{self.indent(level)}({self.simple_statement(n)}{jumps}) NL")

    def if_line(self, level: int, n: int, word: str = "if") -> str:
        return self.rule(f"{word}{level}_{n}",
                         lambda: f"{self.indent(level)}{_literal(word + ' ')} {self.test(n)} HEADER_END")

    def else_line(self, level: int) -> str:
        return self.rule(f"else{level}", lambda: f'{self.indent(level)}"else:\\n"')

    def for_line(self, level: int, n: int) -> str:
        def build() -> str:
            targets = f"({self.for_target(n)} | {_sequence(self.for_target(n - 1), 2, ITEMS)})"
            return f'{self.indent(level)}"for " {targets} IN {self.test(n)} HEADER_END'
        return self.rule(f"for{level}_{n}", build)

    # -- the line machine

    def after_statement(self, stack: str, left: int, elifs: int) -> str:
        """After a complete statement in the blocks `stack`: the end, a blank line (with end_at_blank_line: the
        end), a statement at any open level, or an elif/else continuing a chain."""
        def build() -> str:
            parts = ['""']
            if left >= 1:
                parts.append("NL" if self.end_at_blank_line else f"NL {self.after_statement(stack, left - 1, elifs)}")
                parts += [self.statement_at(stack[:level], left, elifs) for level in range(len(stack) + 1)]
            if left >= 2:
                parts += [self.continuation(stack[:level + 1], left, elifs)
                          for level in range(len(stack)) if stack[level] == _IF]
            return _alternatives(*parts)
        return self.rule(f"s{left}_{stack}_{elifs}", build)

    def after_header(self, stack: str, left: int, elifs: int) -> str:
        """After a header: blank lines, then the block's first statement."""
        return self.rule(f"h{left}_{stack}_{elifs}", lambda: _alternatives(
            f"NL {self.after_header(stack, left - 1, elifs)}" if left >= 2 and not self.end_at_blank_line else None,
            self.statement_at(stack, left, elifs)))

    def statement_at(self, prefix: str, left: int, elifs: int) -> str:
        """A statement line at the level len(prefix) inside the blocks `prefix`, then what may follow."""
        def build() -> str:
            level = len(prefix)
            n = self.levels(level, self.max_lines - left, elifs)
            parts = [f"{self.line(level, _FOR in prefix, n)} {self.after_statement(prefix, left - 1, elifs)}"]
            if level < self.max_depth and left >= 2:
                parts.append(f"{self.if_line(level, n)} {self.after_header(prefix + _IF, left - 1, elifs)}")
                parts.append(f"{self.for_line(level, n)} {self.after_header(prefix + _FOR, left - 1, elifs)}")
            return _alternatives(*parts)
        return self.rule(f"d{left}_{prefix}_{elifs}", build)

    def continuation(self, chain: str, left: int, elifs: int) -> str:
        """An elif or else line at the level of the if chain that ends `chain`, then its block."""
        def build() -> str:
            level = len(chain) - 1
            more = min(elifs + 1, ELIFS_COUNTED)
            n = self.levels(level, self.max_lines - left, more)
            return _alternatives(
                f"{self.if_line(level, n, 'elif')} {self.after_header(chain, left - 1, more)}",
                f"{self.else_line(level)} {self.after_header(chain[:-1] + _ELSE, left - 1, elifs)}")
        return self.rule(f"x{left}_{chain}_{elifs}", build)

    def opening(self, left: int, comments: int, required: bool = False) -> str:
        """Before the first statement: up to `comments` comment lines (if allowed) and blank lines;
        `required`: the output starts with a comment line."""
        def build() -> str:
            if required:
                return f"COMMENT {self.opening(left - 1, comments - 1)}"
            parts = []
            if left >= 2:
                if self.comments and comments > 0:
                    parts.append(f"COMMENT {self.opening(left - 1, comments - 1)}")
                parts.append(f"NL {self.opening(left - 1, comments)}")
            parts.append(self.statement_at("", left, 0))
            return _alternatives(*parts)
        return self.rule(f"o{left}_{comments}{'r' if required else ''}", build)

    def grammar(self) -> str:
        start = self.opening(self.max_lines, self.max_comments, required=self.comments == "required")
        lines = [f"start: {start}", *(f"{name}: {body}" for name, body in self.rules.items())]
        return "\n".join([*lines, *self.terminals()]) + "\n"
