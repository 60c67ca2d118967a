"""The transformers backend (torch, CPU): a safetensors folder or a catalog GGUF, masked by llguidance."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.chat import ChatFormat, chat_format_for
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.decode_loop import StepResult, TextCollector, finish_completion
from nlap_local.backends.errors import BackendError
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


def _require_hf() -> tuple[Any, Any]:
    try:
        import torch
        import transformers
    except ImportError as exc:
        raise MissingExtraError(getattr(exc, "name", None) or "transformers", "hf", "The transformers backend") from exc
    return torch, transformers


def hf_runtime(options: LocalOptions) -> tuple[Any, Any, Any, int]:
    """(torch, transformers, llguidance, threads) for a transformers backend: offline unless `options` allow
    the hub (a missing file must fail, not start a download), torch set to the options' threads."""
    if not options.allow_online:
        os.environ["HF_HUB_OFFLINE"] = "1"
    torch, transformers = _require_hf()
    llg = require_llguidance("hf")
    threads = options.threads()
    torch.set_num_threads(threads)
    return torch, transformers, llg, threads


def decode_tokens(logits: Any, forward: Any, processor: Any, picker: TokenPicker, collector: TextCollector,
                  eos: set[int]) -> None:
    """The decode loop of both transformers backends: mask `logits`, pick a token, hand it to `collector`,
    and until it says stop, `forward(token)` for the next logits."""
    while True:
        if processor is not None:
            logits = processor(None, logits[None, :])[0]
        token = picker.pick(logits.numpy(), None)
        if collector.step(token, token in eos) is not StepResult.CONTINUE:
            return
        logits = forward(token)


class TransformersBackend:
    """A causal LM in float32 on CPU. Keeps the KV cache of the last request for prefix reuse."""

    name = "transformers"
    capabilities = Capabilities(constraint="llguidance", free_reasoning=True, prefix_reuse=True, token_ids=True,
                                deterministic=True, seeded_sampling=True)

    def __init__(self, folder: Path, model_id: str, model_sha256: str, chat_format: ChatFormat | None,
                 options: LocalOptions | None = None) -> None:
        options = options or LocalOptions()
        self._torch, transformers, self._llg, self.threads = hf_runtime(options)
        self.model_id, self.model_sha256 = model_id, model_sha256
        try:
            self._tokenizer = transformers.AutoTokenizer.from_pretrained(str(folder))
            self._model = transformers.AutoModelForCausalLM.from_pretrained(str(folder), dtype="float32")
        except (OSError, ValueError) as exc:
            raise BackendError(f"transformers could not load {folder}: {exc}") from exc
        self._model.eval()
        self.n_vocab = int(self._model.get_output_embeddings().weight.shape[0])
        if chat_format is None:
            template = getattr(self._tokenizer, "chat_template", None) or options.chat_template
            if not template:
                raise BackendError(f"{folder} has no chat template.", hint="Pass one (LocalOptions.chat_template).")
            chat_format = ChatFormat(template, self._tokenizer.bos_token or "", self._tokenizer.eos_token or "",
                                     f"folder:{folder}")
        self.chat_format = chat_format
        self._eos = self._eos_ids(transformers)
        self._lltokenizer: Any = None
        self._maskers = MaskerCache(self.build_masker)
        self._fed: list[int] = []  # tokens whose keys/values are in self._cache
        self._cache: Any = None

    @classmethod
    def from_entry(cls, entry: ModelEntry, options: LocalOptions | None = None) -> TransformersBackend:
        """Load a catalog model: its GGUF, converted once to safetensors under $NLAP_HOME/hf."""
        from nlap_local.backends.fetch import require_cached
        from nlap_local.backends.hf_convert import ensure_converted

        options = options or LocalOptions()
        if not options.allow_online:
            os.environ["HF_HUB_OFFLINE"] = "1"
        _, transformers = _require_hf()
        if entry.format == "hf_folder" and entry.local_path is not None:  # a referenced folder, used where it is
            return cls(entry.local_path, entry.id, entry.sha256, None, options)
        gguf = require_cached(entry)
        folder = ensure_converted(entry, gguf, transformers)
        tokenizer = transformers.AutoTokenizer.from_pretrained(str(folder))
        chat = chat_format_for(entry, gguf, tokenizer.bos_token or "", tokenizer.eos_token or "", options.chat_template)
        return cls(folder, entry.id, entry.sha256, chat, options)

    @classmethod
    def from_folder(cls, folder: Path, options: LocalOptions | None = None) -> TransformersBackend:
        """Load an HF model folder (config, safetensors, tokenizer with a chat template)."""
        return cls(folder, folder.name, "", None, options)

    def _eos_ids(self, transformers: Any) -> set[int]:
        ids = {self._tokenizer.eos_token_id}
        config_eos = getattr(self._model.generation_config, "eos_token_id", None)
        ids.update(config_eos if isinstance(config_eos, list) else [config_eos])
        # The template's end-of-turn token ends the reply even where the config names another EOS.
        if self.chat_format.eos_token:
            ids.add(self._tokenizer.convert_tokens_to_ids(self.chat_format.eos_token))
        return {i for i in ids if isinstance(i, int) and i >= 0}

    def build_masker(self, constraint: OutputConstraint) -> TokenMasker:
        """A fresh masker of `constraint` on this model's vocabulary (requests take cached ones)."""
        if self._lltokenizer is None:
            import llguidance.hf

            self._lltokenizer = llguidance.hf.from_tokenizer(self._tokenizer, n_vocab=self.n_vocab,
                                                             eos_token=sorted(self._eos))
        return TokenMasker(self._llg, self._lltokenizer, constraint, self.n_vocab)

    def tokenize_prompt(self, request: GenerationRequest) -> list[int]:
        """Prompt tokens; the rendered template already carries any BOS the model needs."""
        text = self.chat_format.render(request.messages)
        return list(self._tokenizer(text, add_special_tokens=False)["input_ids"])

    def generate(self, request: GenerationRequest) -> Completion:
        """Greedy (or seeded) decoding with a KV cache; masked by llguidance under a constraint."""
        from nlap_local.backends.hf_processor import GuidanceLogitsProcessor

        torch = self._torch
        masker = self._maskers.get(request.constraint) if request.constraint else None
        prompt = self.tokenize_prompt(request)
        processor = GuidanceLogitsProcessor(masker, len(prompt)) if masker else None
        collector = TextCollector(lambda ids: self._tokenizer.decode(ids).encode("utf-8"), request, masker)
        picker = TokenPicker(request.sampling)
        start = time.perf_counter()
        with torch.inference_mode():
            reused, logits = self._prefill(prompt)
            first = time.perf_counter()
            decode_tokens(logits, lambda token: self._forward([token]), processor, picker, collector, self._eos)
        end = time.perf_counter()
        # the first token came out of the prefill; decode time starts after it
        return finish_completion(collector, request, self.name, self.model_id, len(prompt), reused,
                                 first - start, end - first)

    def _prefill(self, prompt: list[int]) -> tuple[int, Any]:
        reused = min(common_prefix_length(self._fed, prompt), len(prompt) - 1) if self._cache is not None else 0
        if reused > 0:
            if len(self._fed) > reused:
                self._cache.crop(reused - len(self._fed))  # a negative count: drop that many from the end
            self._fed = self._fed[:reused]
        else:
            from transformers import DynamicCache

            self._cache, self._fed = DynamicCache(), []
        return reused, self._forward(prompt[reused:])

    def _forward(self, tokens: list[int]) -> Any:
        ids = self._torch.tensor([tokens], dtype=self._torch.long)
        out = self._model(input_ids=ids, cache=self._cache, use_cache=True)
        self._fed.extend(tokens)
        return out.logits[0, -1].float()

    def reset(self) -> None:
        """Forget the KV cache (the next prompt is evaluated in full)."""
        self._cache, self._fed = None, []

    @property
    def fast_forward(self) -> bool:
        """Always off: this loop takes one step per token, forced or not (capabilities.fast_forward is False)."""
        return False

    @fast_forward.setter
    def fast_forward(self, on: bool) -> None:
        if on:
            raise BackendError("The transformers backend cannot decode forced tokens as one batch (fast-forward).",
                               hint="Check backend.capabilities.fast_forward before turning it on.")

    def close(self) -> None:
        """Drop the model."""
        self._cache = self._model = None


_DECLARED: LocalBackendClass = TransformersBackend  # mypy checks the class against the declared surface here
