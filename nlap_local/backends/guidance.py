"""llguidance glue shared by the local backends: compile a constraint once, fill token masks per step."""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.errors import BackendError, ConstraintError
from nlap_local.core.errors import MissingExtraError

PROGRAM_STEP_MAX_ITEMS = 200_000  # llguidance's per-mask Earley item cap for whole-output grammars (default 50k)


def require_llguidance(extra: str) -> Any:
    """The llguidance module, or the install hint for `extra`."""
    try:
        import llguidance
    except ImportError as exc:
        raise MissingExtraError("llguidance", extra, "Grammar-constrained decoding") from exc
    return llguidance


def grammar_text(llg: Any, constraint: OutputConstraint) -> str:
    """The llguidance grammar for `constraint` (JSON Schema alone, or Lark: free reasoning, or its own grammar)."""
    if constraint.reasoning is None and constraint.grammar is None:
        return str(llg.LLMatcher.grammar_from_json_schema(constraint.grammar_schema()))
    return str(llg.LLMatcher.grammar_from_lark(constraint.lark_grammar()))


def compile_matcher(llg: Any, tokenizer: Any, constraint: OutputConstraint) -> Any:
    """A fresh llguidance matcher for `constraint`; a grammar llguidance refuses is a ConstraintError."""
    grammar = grammar_text(llg, constraint)
    limits = None
    if constraint.grammar is not None:
        # a program grammar's Earley rows can outgrow the default 50k items in a mask step (a 150k-token
        # vocabulary); its errors would otherwise quote the whole 700 KB grammar
        limits = llg.LLParserLimits(step_max_items=PROGRAM_STEP_MAX_ITEMS, verbose_errors=False)
    is_error, messages = llg.LLMatcher.validate_grammar_with_warnings(grammar, tokenizer, limits=limits)
    if is_error:
        raise ConstraintError(f"The output constraint '{constraint.name}' cannot be compiled by llguidance: "
                              f"{messages[0] if messages else 'unknown error'}")
    matcher = llg.LLMatcher(tokenizer, grammar, log_level=0, limits=limits)
    if matcher.is_error():
        raise ConstraintError(f"The output constraint '{constraint.name}' cannot be compiled by llguidance: "
                              f"{matcher.get_error()}")
    return matcher


def catch_up(matcher: Any, tokens: list[int]) -> bool:
    """Feed `tokens` to a fresh matcher; whether it took them all (llguidance returns True or a count)."""
    taken = matcher.consume_tokens(tokens)
    return not (taken is False or (not isinstance(taken, bool) and taken != len(tokens)) or matcher.is_error())


class AllowedTokens:
    """The tokens a grammar allows next, as llguidance's bitmask (bit t of 32-bit word t // 32). One token's
    bit is cheap to read; the bool array over the vocabulary is unpacked only when asked, which a greedy
    pick whose best token is allowed never does (for a 152k-entry vocabulary that saves about 1 ms a token).
    Valid until its masker computes the next mask."""

    def __init__(self, words: Any, n_vocab: int) -> None:
        self._words, self.n_vocab = words, n_vocab

    def permits(self, token: int) -> bool:
        return 0 <= token < self.n_vocab and bool((int(self._words[token >> 5]) >> (token & 31)) & 1)

    def array(self) -> Any:
        """A bool array of `n_vocab` entries: which tokens the grammar allows."""
        import numpy as np

        return np.unpackbits(self._words.view(np.uint8), bitorder="little", count=self.n_vocab).view(bool)


class TokenMasker:
    """One llguidance matcher per compiled constraint, reset per request, with a reusable mask buffer.

    `n_vocab` is the width of the model's logits (it may exceed the tokenizer's word count: padding rows).
    A constraint with `staging` is tightened as the text grows: whenever a token closes a JSON object the
    staging is asked for the constraint of the rest, and the matcher is swapped for one of that grammar,
    caught up with every token so far (`stages` counts the swaps).
    """

    def __init__(self, llg: Any, tokenizer: Any, constraint: OutputConstraint, n_vocab: int) -> None:
        import numpy as np

        self._pristine = compile_matcher(llg, tokenizer, constraint)
        self._llg, self._tokenizer, self._staging = llg, tokenizer, constraint.staging
        self._stage_cache: dict[OutputConstraint, Any] = {}  # shared by forks: the same stages recur
        self.matcher = self._pristine.deep_copy()
        self.n_vocab = n_vocab
        self._words = (n_vocab + 31) // 32
        self._mask = np.zeros(self._words, dtype=np.int32)
        self._np = np
        self.consumed = 0  # tokens taken since reset (lets a logits processor catch up from input_ids)
        self._start_request()

    def _start_request(self) -> None:
        self._tokens: list[int] = []
        self._text = b""
        self._stage: OutputConstraint | None = None
        self.stages = 0

    def fork(self) -> TokenMasker:
        """Another masker of the same compiled grammar, at its start, with its own matcher and mask buffer:
        several sequences decoded together each need one."""
        twin = object.__new__(TokenMasker)
        twin._pristine, twin.n_vocab, twin._words, twin._np = self._pristine, self.n_vocab, self._words, self._np
        twin._llg, twin._tokenizer, twin._staging = self._llg, self._tokenizer, self._staging
        twin._stage_cache = self._stage_cache
        twin._mask = self._np.zeros(self._words, dtype=self._np.int32)
        twin.matcher = self._pristine.deep_copy()
        twin.consumed = 0
        twin._start_request()
        return twin

    def reset(self) -> None:
        """Back to the start of the grammar, for the next request."""
        # A copy of the untouched matcher: reset() does not always recover a matcher that stopped.
        self.matcher = self._pristine.deep_copy()
        self.consumed = 0
        self._start_request()

    def allowed(self) -> AllowedTokens:
        """Which tokens the grammar allows next."""
        self.matcher.unsafe_compute_mask_ptr(self._mask.ctypes.data, self._mask.nbytes)
        return AllowedTokens(self._mask.view(self._np.uint32), self.n_vocab)

    def consume(self, token: int) -> None:
        """Advance the matcher by a sampled token; a refused token means the mask was not applied (a bug)."""
        if not self.matcher.consume_token(token):
            raise BackendError(f"The grammar refused token {token} after masking: {self.matcher.get_error()}")
        self.consumed += 1
        if self._staging is not None:
            self._tokens.append(token)
            piece = bytes(self._tokenizer.decode_bytes([token]))
            self._text += piece
            if b"}" in piece:
                self._restage()

    def _restage(self) -> None:
        """Swap to the staging's constraint for the text so far, if it changed."""
        assert self._staging is not None
        stage = self._staging.refine(self._text.decode("utf-8", errors="replace"))
        if stage is None or stage == self._stage:
            return
        pristine = self._stage_cache.get(stage)
        if pristine is None:
            pristine = self._stage_cache[stage] = compile_matcher(self._llg, self._tokenizer, stage)
            while len(self._stage_cache) > 256:
                self._stage_cache.pop(next(iter(self._stage_cache)))
        matcher = pristine.deep_copy()
        if not catch_up(matcher, self._tokens):
            raise BackendError(f"The staged constraint '{stage.name}' refuses the text written so far "
                               f"({self._text[-80:]!r}): {matcher.get_error()}")
        self.matcher, self._stage = matcher, stage
        self.stages += 1

    def forced_tokens(self) -> list[int]:
        """The tokens the grammar allows as the only continuation from here (not yet consumed). With staging
        the run stops after a token that closes an object: the grammar may change there."""
        forced = list(self.matcher.compute_ff_tokens())
        if self._staging is None:
            return forced
        for i, token in enumerate(forced):
            if b"}" in bytes(self._tokenizer.decode_bytes([token])):
                return forced[: i + 1]
        return forced

    def tokens_of(self, text: str) -> list[int]:
        """`text` in this masker's vocabulary, as the model would write it."""
        return list(self._tokenizer.tokenize_str(text))

    def text_of(self, tokens: list[int]) -> str:
        """The text of `tokens` in this masker's vocabulary."""
        return str(self._tokenizer.decode_str(tokens))

    @property
    def done(self) -> bool:
        """The grammar is complete and admits nothing but end-of-sequence."""
        return bool(self.matcher.is_stopped())

    @property
    def accepting(self) -> bool:
        """The text so far is a complete match (EOS would be allowed)."""
        return bool(self.matcher.is_accepting())


class MaskerCache:
    """Compiled constraints by value: compiling costs milliseconds, a sweep reuses a few constraints often."""

    def __init__(self, build: Any, size: int = 16) -> None:
        self._build = build
        self._size = size
        self._items: OrderedDict[OutputConstraint, TokenMasker] = OrderedDict()

    def get(self, constraint: OutputConstraint) -> TokenMasker:
        """The masker for `constraint`, reset and ready."""
        masker = self._items.pop(constraint, None) or self._build(constraint)
        self._items[constraint] = masker
        while len(self._items) > self._size:
            self._items.popitem(last=False)
        masker.reset()
        return masker
