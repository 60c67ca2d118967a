"""The llama.cpp backend (llama-cpp-python): GGUF from the catalog, llguidance masks, prefix reuse."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from nlap_local.backends.batch_decode import Job, MultiSequenceContext
from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.chat import ChatFormat, chat_format_for
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.decode_loop import StepResult, TextCollector, finish_completion
from nlap_local.backends.errors import CONTEXT_HINT, BackendError, ContextWindowFull
from nlap_local.backends.guidance import MaskerCache, TokenMasker, require_llguidance
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import (
    Completion,
    GenerationRequest,
    LocalBackendClass,
    common_prefix_length,
)
from nlap_local.backends.sampling import TokenPicker
from nlap_local.core.errors import MissingExtraError


def _require_llama() -> Any:
    try:
        import llama_cpp
    except ImportError as exc:
        raise MissingExtraError("llama_cpp", "llama", "The llama.cpp backend") from exc
    return llama_cpp


class LlamaCppBackend:
    """A GGUF model in llama-cpp-python. One instance holds one model; calls are sequential."""

    name = "llama_cpp"
    capabilities = Capabilities(constraint="llguidance", free_reasoning=True, prefix_reuse=True, token_ids=True,
                                deterministic=True, seeded_sampling=True, fast_forward=True, multi_sequence=True)

    def __init__(self, entry: ModelEntry, path: Path, options: LocalOptions | None = None) -> None:
        options = options or LocalOptions()
        llama_cpp = _require_llama()
        import numpy as np

        self._llg = require_llguidance("llama")
        self.model_id = entry.id
        self.model_sha256 = entry.sha256
        self.threads = options.threads()
        try:
            self._llm = llama_cpp.Llama(str(path), n_ctx=options.context(entry.context_length),
                                        n_threads=self.threads, n_threads_batch=self.threads,
                                        seed=0, verbose=options.verbose)
        except (ValueError, RuntimeError) as exc:
            raise BackendError(f"llama.cpp could not load {path}: {exc}") from exc
        self._vocab = llama_cpp.llama_model_get_vocab(self._llm.model)
        self._llama_cpp = llama_cpp
        self._np = np
        self._ctx = self._llm.ctx
        self.n_ctx = int(self._llm.n_ctx())
        self._n_batch = int(self._llm.n_batch)
        self._held: list[int] = []  # the tokens in llama.cpp's KV state (sequence 0), in order
        self.fast_forward = options.fast_forward
        self.n_vocab = int(self._llm.n_vocab())
        self.chat_format: ChatFormat = _chat_format(self._llm, entry, path, options.chat_template)
        self._lltokenizer: Any = None  # built on first constrained request (~0.3-1 s), then kept
        self._maskers = MaskerCache(self.build_masker)
        self.sequences = options.sequences
        self.batch_invariant = options.batch_invariant
        self.speculate = options.speculate
        self._seq_ctx = options.context(entry.context_length)  # KV cells of each batched sequence
        self._multi: MultiSequenceContext | None = None  # created by the first generate_stream

    @classmethod
    def from_entry(cls, entry: ModelEntry, options: LocalOptions | None = None) -> LlamaCppBackend:
        """Load the catalog entry's verified GGUF from the cache."""
        from nlap_local.backends.fetch import require_cached

        return cls(entry, require_cached(entry), options)

    def build_masker(self, constraint: OutputConstraint) -> TokenMasker:
        """A fresh masker of `constraint` on this model's vocabulary (requests take cached ones)."""
        if self._lltokenizer is None:
            import warnings

            from llguidance.llamacpp import lltokenizer_from_vocab

            with warnings.catch_warnings():  # it calls a deprecated llama_cpp accessor once per token
                warnings.simplefilter("ignore", DeprecationWarning)
                self._lltokenizer = lltokenizer_from_vocab(self._vocab, n_vocab=self.n_vocab)
        return TokenMasker(self._llg, self._lltokenizer, constraint, self.n_vocab)

    def tokenize_prompt(self, request: GenerationRequest) -> list[int]:
        """The prompt tokens. The template renders BOS itself where the model wants one, so none is added."""
        return _prompt_tokens(self._llm, self.chat_format, request)

    def generate(self, request: GenerationRequest) -> Completion:
        """Greedy (or seeded) decoding, masked by llguidance when the request has a constraint.

        The loop talks to llama.cpp directly (one `llama_decode` per step, logits read in place), so the
        kit adds little beyond the model's own work. Tokens the grammar forces are decoded together in
        one batch when `fast_forward` is on: they cost one step instead of one each. In batch-invariant mode
        the request runs alone through the batch context instead, in its fixed-shape steps, and so it does
        when speculating.
        """
        if self.batch_invariant or self.speculate:
            # drained, not left suspended: a stream closed midway forgets the held prefix
            [(_, answer)] = list(self.generate_stream([request]))
            if isinstance(answer, Exception):
                raise answer
            return answer
        masker = self._maskers.get(request.constraint) if request.constraint else None
        prompt = self.tokenize_prompt(request)
        if len(prompt) + request.sampling.max_tokens > self.n_ctx:
            raise ContextWindowFull(f"The prompt ({len(prompt)} tokens) plus max_tokens "
                                    f"({request.sampling.max_tokens}) exceeds the context window ({self.n_ctx}).",
                                    hint=CONTEXT_HINT)
        picker = TokenPicker(request.sampling)
        collector = TextCollector(lambda ids: self._llm.detokenize(ids), request, masker)
        start = time.perf_counter()
        reused = self._prefill(prompt)
        first = None
        while True:
            token = picker.pick(self._last_logits(), masker.allowed() if masker else None)
            if first is None:
                first = time.perf_counter()
            is_eog = bool(self._llama_cpp.llama_vocab_is_eog(self._vocab, token))
            result = collector.step(token, is_eog)
            batch = [token]
            if masker is not None and self.fast_forward and result is StepResult.CONTINUE:
                for forced in masker.forced_tokens():
                    result = collector.step(forced, False)
                    collector.forced += 1
                    batch.append(forced)
                    if result is not StepResult.CONTINUE:
                        break
            if result is not StepResult.CONTINUE:
                break
            self._decode(batch)
        end = time.perf_counter()
        return finish_completion(collector, request, self.name, self.model_id, len(prompt), reused,
                                 first - start, end - first)

    def generate_stream(self, requests: Iterable[GenerationRequest]) -> Iterator[tuple[int, Completion | Exception]]:
        """Completions as they finish, `sequences` decoded together in a second context with a KV stream
        of n_ctx cells per sequence (continuous batching: a finished sequence's slot takes the next request
        at once; the prompts' shared prefix is evaluated once). With `sequences` 1 this is `generate` one
        after another, unless batch-invariant or speculating (then the batch context runs one sequence)."""
        if self.sequences == 1 and not (self.batch_invariant or self.speculate):
            for index, request in enumerate(requests):
                yield index, self.generate(request)
            return
        if self._multi is None:
            self._multi = MultiSequenceContext(
                self._llama_cpp, self._llm.model, self._vocab, self.n_vocab, self._seq_ctx, self.sequences,
                self.threads, lambda ids: self._llm.detokenize(ids), self.fast_forward,
                invariant=self.batch_invariant, speculate=self.speculate)

        def jobs() -> Iterator[Job]:
            for request in requests:
                masker = self._maskers.get(request.constraint).fork() if request.constraint else None
                yield request, self.tokenize_prompt(request), masker

        yield from self._multi.stream(jobs(), self.name, self.model_id)

    def batch_rows(self) -> dict[str, int]:
        """Rows the batch context has decoded, by kind (prefill, decode, padding, draft); empty before its first
        use."""
        return dict(self._multi.rows) if self._multi is not None else {}

    def drafts_accepted(self) -> int:
        """Draft rows (speculating) whose guess the sequence then picked."""
        return self._multi.drafts_accepted if self._multi is not None else 0

    def _prefill(self, prompt: list[int]) -> int:
        """Keep the longest cached prefix, evaluate the rest; returns how many prompt tokens were reused."""
        # The last prompt token is always evaluated on its own, as it is when the whole prompt is cached:
        # a token's logits differ slightly between a batch of one and a longer batch, and a cold cache must
        # give the same greedy text as a warm one.
        reused = min(common_prefix_length(self._held, prompt), len(prompt) - 1)
        memory = self._llama_cpp.llama_get_memory(self._ctx)
        if reused == 0 or not self._llama_cpp.llama_memory_seq_rm(memory, 0, reused, -1):
            self._llama_cpp.llama_memory_clear(memory, True)
            reused = 0
        del self._held[reused:]
        self._decode(prompt[reused:-1])
        self._decode(prompt[-1:])
        return reused

    def _decode(self, tokens: list[int]) -> None:
        """Append `tokens` to the KV state, n_batch at a time; logits come out for the last one."""
        llama_cpp = self._llama_cpp
        for i in range(0, len(tokens), self._n_batch):
            chunk = tokens[i: i + self._n_batch]
            ids = (llama_cpp.llama_token * len(chunk))(*chunk)
            code = llama_cpp.llama_decode(self._ctx, llama_cpp.llama_batch_get_one(ids, len(chunk)))
            if code != 0:
                self._held.clear()
                raise BackendError(f"llama.cpp could not decode {len(chunk)} tokens after {len(self._held)} "
                                   f"(llama_decode returned {code}).",
                                   hint="The context window may be full: lower max_tokens or raise n_ctx.")
            self._held.extend(chunk)

    def _last_logits(self) -> Any:
        """The logits row of the last decoded token: a view of llama.cpp's buffer, valid until the next decode."""
        pointer = self._llama_cpp.llama_get_logits_ith(self._ctx, -1)
        return self._np.ctypeslib.as_array(pointer, shape=(self.n_vocab,))

    def reset(self) -> None:
        """Forget the KV state (the next prompt is evaluated in full); benchmarks use it."""
        self._llama_cpp.llama_memory_clear(self._llama_cpp.llama_get_memory(self._ctx), True)
        self._held.clear()
        if self._multi is not None:
            self._multi.reset()

    def close(self) -> None:
        """Free the model."""
        multi, self._multi = self._multi, None
        if multi is not None:
            multi.close()
        llm, self._llm = self._llm, None
        if llm is not None:
            llm.close()


_DECLARED: LocalBackendClass = LlamaCppBackend  # mypy checks the class against the declared surface here


class LlamaTokenizer:
    """A catalog GGUF's tokenizer and chat format alone (vocab only, no weights): prompt token counts cheaply."""

    def __init__(self, entry: ModelEntry, path: Path, chat_template: str | None = None) -> None:
        llama_cpp = _require_llama()
        self._llm = llama_cpp.Llama(str(path), vocab_only=True, verbose=False)
        self.chat_format = _chat_format(self._llm, entry, path, chat_template)

    @classmethod
    def from_entry(cls, entry: ModelEntry) -> LlamaTokenizer:
        from nlap_local.backends.fetch import require_cached

        return cls(entry, require_cached(entry))

    def tokenize_prompt(self, request: GenerationRequest) -> list[int]:
        """The same tokens LlamaCppBackend.tokenize_prompt gives."""
        return _prompt_tokens(self._llm, self.chat_format, request)

    def guidance_tokenizer(self) -> Any:
        """The vocabulary as llguidance's tokenizer (what the backend's grammars compile against)."""
        import warnings

        require_llguidance("llama")  # the install hint, before the submodule import fails bare
        from llguidance.llamacpp import lltokenizer_from_vocab

        vocab = _require_llama().llama_model_get_vocab(self._llm.model)
        with warnings.catch_warnings():  # it calls a deprecated llama_cpp accessor once per token
            warnings.simplefilter("ignore", DeprecationWarning)
            return lltokenizer_from_vocab(vocab, n_vocab=int(self._llm.n_vocab()))

    def close(self) -> None:
        self._llm.close()


def _chat_format(llm: Any, entry: ModelEntry, path: Path, override: str | None) -> ChatFormat:
    def text(token: int) -> str:
        return "" if token < 0 else llm.detokenize([token], special=True).decode("utf-8", errors="replace")

    return chat_format_for(entry, path, text(llm.token_bos()), text(llm.token_eos()), override)


def _prompt_tokens(llm: Any, chat_format: ChatFormat, request: GenerationRequest) -> list[int]:
    text = chat_format.render(request.messages)
    return list(llm.tokenize(text.encode("utf-8"), add_bos=False, special=True))
