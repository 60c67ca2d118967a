"""Converts a catalog GGUF to a safetensors folder once (transformers dequantizes GGUF to float32 on every load)."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.errors import BackendError
from nlap_local.core.paths import cache_writes, nlap_home
from nlap_local.core.progress import note

HF_ARCHITECTURES = ("llama", "qwen2")  # what transformers' GGUF loader handles among the catalog's models
MARKER = "nlap-converted.json"


def converted_dir(entry: ModelEntry) -> Path:
    """Where the safetensors copy of `entry` lives: keyed by the GGUF's sha256, so a new file converts anew."""
    return nlap_home() / "hf" / f"{entry.id}-{entry.sha256[:16]}"


def ensure_converted(entry: ModelEntry, gguf_path: Path, transformers: Any) -> Path:
    """The safetensors folder for `entry`, converting the GGUF first if needed (24-60 s, once)."""
    target = converted_dir(entry)
    if (target / MARKER).is_file():
        return target
    if entry.architecture not in HF_ARCHITECTURES:
        raise BackendError(f"transformers cannot load the {entry.architecture} GGUF of '{entry.id}'; it reads "
                           f"{', '.join(HF_ARCHITECTURES)} only.", hint="Use the llama_cpp backend for this model.")
    note(f"{entry.id}: converting {gguf_path.name} to safetensors (float32) in {target} -- once")
    with cache_writes("a transformers conversion"):
        target.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f".{entry.id}-", dir=target.parent))
    try:
        folder, name = str(gguf_path.parent), gguf_path.name
        tokenizer = transformers.AutoTokenizer.from_pretrained(folder, gguf_file=name)
        model = _load_gguf_model(transformers, folder, name)
        model.save_pretrained(work, safe_serialization=True)
        tokenizer.save_pretrained(work)
        (work / MARKER).write_text(json.dumps({"model": entry.id, "gguf_sha256": entry.sha256,
                                               "transformers": transformers.__version__}, indent=2))
        if target.exists():  # a half-written folder from an interrupted run
            shutil.rmtree(target)
        os.replace(work, target)
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return target


def _load_gguf_model(transformers: Any, folder: str, name: str) -> Any:
    """The model dequantized from the GGUF, built by hand: `from_pretrained(gguf_file=)` insists on accelerate."""
    import torch
    from transformers.modeling_gguf_pytorch_utils import load_gguf_checkpoint

    config = transformers.AutoConfig.from_pretrained(folder, gguf_file=name)
    model = transformers.AutoModelForCausalLM.from_config(config, dtype=torch.float32)
    state = load_gguf_checkpoint(str(Path(folder) / name), return_tensors=True, model_to_load=model)["tensors"]
    result = model.load_state_dict(state, strict=False)
    tied = {"lm_head.weight"} if getattr(config, "tie_word_embeddings", False) else set()
    missing = set(result.missing_keys) - tied
    if missing or result.unexpected_keys:
        raise BackendError(f"The GGUF {name} does not map onto the {config.model_type} model: missing "
                           f"{sorted(missing)[:5]}, unexpected {sorted(result.unexpected_keys)[:5]}.")
    model.tie_weights()
    return model
