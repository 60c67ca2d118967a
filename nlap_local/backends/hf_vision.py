"""The transformers vision backend: an image-text-to-text model folder (a VLM) on CPU, its text masked by llguidance."""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.decode_loop import TextCollector, finish_completion
from nlap_local.backends.errors import BackendError
from nlap_local.backends.guidance import MaskerCache, TokenMasker
from nlap_local.backends.hf import decode_tokens, hf_runtime
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import Completion, GenerationRequest, Message, TextPart
from nlap_local.backends.sampling import TokenPicker


class TransformersVisionBackend:
    """A Hugging Face image-text-to-text model (`AutoModelForImageTextToText` and its `AutoProcessor`) in float32.

    The processor's chat template writes the prompt with a placeholder per picture and the processor expands
    it into the model's image tokens, so any architecture transformers ships in that class loads (LLaVA,
    Idefics3/SmolVLM, Qwen2-VL, Gemma 3, ...). Every request is prefilled whole: pictures change from one
    request to the next, so there is no prefix to keep.
    """

    name = "transformers"
    capabilities = Capabilities(constraint="llguidance", free_reasoning=True, token_ids=True, deterministic=True,
                                seeded_sampling=True, images=True)

    def __init__(self, folder: Path, model_id: str, model_sha256: str, options: LocalOptions | None = None) -> None:
        self._torch, transformers, self._llg, self.threads = hf_runtime(options or LocalOptions())
        self.model_id, self.model_sha256 = model_id, model_sha256
        try:
            self._processor = transformers.AutoProcessor.from_pretrained(str(folder))
            self._model = transformers.AutoModelForImageTextToText.from_pretrained(str(folder), dtype="float32")
        except (OSError, ValueError, KeyError) as exc:
            raise BackendError(f"transformers could not load {folder} as an image-text-to-text model: {exc}",
                               hint="Name a folder with a vision model's config, weights and processor "
                                    "(what AutoModelForImageTextToText and AutoProcessor load).") from exc
        tokenizer = getattr(self._processor, "tokenizer", None)
        if tokenizer is None or not getattr(self._processor, "chat_template", None):
            raise BackendError(f"{folder} has no tokenizer or no chat template in its processor.",
                               hint="The processor's chat template (chat_template.jinja) writes the prompts.")
        self._tokenizer: Any = tokenizer
        self._model.eval()
        self.n_vocab = int(self._model.get_output_embeddings().weight.shape[0])
        self._eos = self._eos_ids()
        self._lltokenizer: Any = None
        self._maskers = MaskerCache(self.build_masker)

    @classmethod
    def from_entry(cls, entry: ModelEntry, options: LocalOptions | None = None) -> TransformersVisionBackend:
        """Load a referenced Hugging Face folder (`entry.format == "hf_folder"`) where it is."""
        if entry.format != "hf_folder" or entry.local_path is None:
            raise BackendError(f"{entry.ref} is not a Hugging Face model folder; the vision backend loads only those.")
        return cls(entry.local_path, entry.id, entry.sha256, options)

    def _eos_ids(self) -> set[int]:
        ids = {self._tokenizer.eos_token_id}
        config_eos = getattr(self._model.generation_config, "eos_token_id", None)
        ids.update(config_eos if isinstance(config_eos, list) else [config_eos])
        return {i for i in ids if isinstance(i, int) and 0 <= i < self.n_vocab}

    def build_masker(self, constraint: OutputConstraint) -> TokenMasker:
        """A fresh masker of `constraint` on this model's vocabulary (requests take cached ones)."""
        if self._lltokenizer is None:
            import llguidance.hf

            self._lltokenizer = llguidance.hf.from_tokenizer(self._tokenizer, n_vocab=self.n_vocab,
                                                             eos_token=sorted(self._eos))
        return TokenMasker(self._llg, self._lltokenizer, constraint, self.n_vocab)

    def model_inputs(self, request: GenerationRequest) -> dict[str, Any]:
        """The processor's tensors for `request`: the templated prompt's ids and the pictures' pixels."""
        from PIL import Image

        text = self._processor.apply_chat_template([_template_message(m) for m in request.messages],
                                                   add_generation_prompt=True, tokenize=False)
        pictures = [Image.open(io.BytesIO(part.png)).convert("RGB") for m in request.messages for part in m.images]
        inputs: dict[str, Any] = dict(self._processor(text=[text], images=pictures or None, return_tensors="pt"))
        return inputs

    def generate(self, request: GenerationRequest) -> Completion:
        """Greedy (or seeded) decoding with a KV cache; masked by llguidance under a constraint."""
        from transformers import DynamicCache

        from nlap_local.backends.hf_processor import GuidanceLogitsProcessor

        torch = self._torch
        masker = self._maskers.get(request.constraint) if request.constraint else None
        processor = GuidanceLogitsProcessor(masker, 0) if masker else None
        collector = TextCollector(lambda ids: self._tokenizer.decode(ids).encode("utf-8"), request, masker)
        picker = TokenPicker(request.sampling)
        start = time.perf_counter()
        with torch.inference_mode():
            inputs = self.model_inputs(request)
            prompt_tokens = int(inputs["input_ids"].shape[1])
            cache = DynamicCache()
            logits = self._model(**inputs, cache=cache, use_cache=True).logits[0, -1].float()
            first = time.perf_counter()

            def forward(token: int) -> Any:
                ids = torch.tensor([[token]], dtype=torch.long)
                return self._model(input_ids=ids, cache=cache, use_cache=True).logits[0, -1].float()

            decode_tokens(logits, forward, processor, picker, collector, self._eos)
        end = time.perf_counter()
        return finish_completion(collector, request, self.name, self.model_id, prompt_tokens, 0, first - start,
                                 end - first)

    def close(self) -> None:
        """Drop the model."""
        self._model = self._processor = None


def _template_message(message: Message) -> dict[str, Any]:
    """A message as processors' chat templates take it: a list of typed parts, pictures as placeholders."""
    if isinstance(message.content, str):
        return {"role": message.role, "content": [{"type": "text", "text": message.content}]}
    return {"role": message.role,
            "content": [{"type": "text", "text": p.text} if isinstance(p, TextPart) else {"type": "image"}
                        for p in message.content]}
