"""The llama.cpp backend (llama-cpp-python): GGUF from the catalog, llguidance masks, prefix reuse."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.chat import ChatFormat, chat_format_for
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.decode_loop import StepResult, TextCollector, finish_completion
from nlap_local.backends.errors import BackendError
from nlap_local.backends.guidance import MaskerCache, TokenMasker, require_llguidance
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import Completion, GenerationRequest, common_prefix_length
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

    def __init__(self, entry: ModelEntry, path: Path, options: LocalOptions | None = None) -> None:
        options = options or LocalOptions()
        llama_cpp = _require_llama()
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
        self.n_vocab = int(self._llm.n_vocab())
        bos, eos = self._token_text(self._llm.token_bos()), self._token_text(self._llm.token_eos())
        self.chat_format: ChatFormat = chat_format_for(entry, path, bos, eos, options.chat_template)
        self._lltokenizer: Any = None  # built on first constrained request (~0.3-1 s), then kept
        self._maskers = MaskerCache(self._build_masker)

    @classmethod
    def from_entry(cls, entry: ModelEntry, options: LocalOptions | None = None) -> LlamaCppBackend:
        """Load the catalog entry's verified GGUF from the cache."""
        from nlap_local.backends.fetch import require_cached

        return cls(entry, require_cached(entry), options)

    def _token_text(self, token: int) -> str:
        if token < 0:
            return ""
        return self._llm.detokenize([token], special=True).decode("utf-8", errors="replace")

    def _build_masker(self, constraint: OutputConstraint) -> TokenMasker:
        if self._lltokenizer is None:
            import warnings

            from llguidance.llamacpp import lltokenizer_from_vocab

            with warnings.catch_warnings():  # it calls a deprecated llama_cpp accessor once per token
                warnings.simplefilter("ignore", DeprecationWarning)
                self._lltokenizer = lltokenizer_from_vocab(self._vocab, n_vocab=self.n_vocab)
        return TokenMasker(self._llg, self._lltokenizer, constraint, self.n_vocab)

    def tokenize_prompt(self, request: GenerationRequest) -> list[int]:
        """The prompt tokens. The template renders BOS itself where the model wants one, so none is added."""
        text = self.chat_format.render(request.messages)
        return list(self._llm.tokenize(text.encode("utf-8"), add_bos=False, special=True))

    def generate(self, request: GenerationRequest) -> Completion:
        """Greedy (or seeded) decoding, masked by llguidance when the request has a constraint."""
        masker = self._maskers.get(request.constraint) if request.constraint else None
        prompt = self.tokenize_prompt(request)
        if len(prompt) + request.sampling.max_tokens > self._llm.n_ctx():
            raise BackendError(f"The prompt ({len(prompt)} tokens) plus max_tokens ({request.sampling.max_tokens}) "
                               f"exceeds the context window ({self._llm.n_ctx()}).",
                               hint="Load the backend with a larger n_ctx or lower max_tokens.")
        reused = self._reusable_prefix(prompt)
        s = request.sampling
        self._llm.set_seed(s.seed)
        processors = None
        if masker is not None:
            processors = self._llama_cpp.LogitsProcessorList([_MaskProcessor(masker)])
        collector = TextCollector(lambda ids: self._llm.detokenize(ids), request, masker)
        start = time.perf_counter()
        self._prefill_all_but_last(prompt, reused)
        first = start
        generator = self._llm.generate(prompt, top_k=s.top_k if s.top_k > 0 else self.n_vocab, top_p=s.top_p,
                                       min_p=0.0, typical_p=1.0, temp=s.temperature, repeat_penalty=1.0,
                                       logits_processor=processors)
        try:
            for count, token in enumerate(generator):
                if count == 0:
                    first = time.perf_counter()
                is_eog = bool(self._llama_cpp.llama_vocab_is_eog(self._vocab, token))
                if collector.step(token, is_eog) is not StepResult.CONTINUE:
                    break
        finally:
            generator.close()
        end = time.perf_counter()
        return finish_completion(collector, request, self.name, self.model_id, len(prompt), reused,
                                 first - start, end - first)

    def _prefill_all_but_last(self, prompt: list[int], reused: int) -> None:
        # The last prompt token is always evaluated alone, as it is when the prefix is reused: a token's
        # logits differ slightly between a batch of one and a longer batch, and a cold cache must give the
        # same greedy text as a warm one.
        if reused == 0:
            self._llm.reset()
        else:
            self._llm.n_tokens = reused  # eval() drops the KV entries past n_tokens first
        if len(prompt) - 1 > reused:
            self._llm.eval(prompt[reused:-1])

    def _reusable_prefix(self, prompt: list[int]) -> int:
        # Mirrors Llama.generate: it keeps the common prefix, but re-evaluates one token when the whole
        # prompt is cached (it needs fresh logits). Counted before the call, since generate() changes state.
        held = self._llm.n_tokens
        common = common_prefix_length(self._llm.input_ids[:held].tolist(), prompt) if held else 0
        return min(common, len(prompt) - 1)

    def reset(self) -> None:
        """Forget the KV state (the next prompt is evaluated in full); benchmarks use it."""
        self._llm.reset()

    def close(self) -> None:
        """Free the model."""
        llm, self._llm = self._llm, None
        if llm is not None:
            llm.close()


class _MaskProcessor:
    """llama-cpp-python logits processor: tokens the grammar forbids get -inf (the rest is untouched)."""

    def __init__(self, masker: TokenMasker) -> None:
        self._masker = masker
        import numpy as np

        self._np = np

    def __call__(self, input_ids: Any, scores: Any) -> Any:
        allowed = self._masker.allowed()
        return self._np.where(allowed[: scores.shape[0]], scores, -self._np.inf).astype(self._np.float32, copy=False)
