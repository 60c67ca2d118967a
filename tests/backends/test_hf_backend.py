"""transformers backend on SmolLM2 loaded from the same GGUF: valid, deterministic, prefix reuse."""

from __future__ import annotations

from typing import Any

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.hf_convert import MARKER, converted_dir
from nlap_local.benchmarks.backends import SCENES

from .backend_helpers import IDS, planning_request


def test_constrained_plan_is_valid_and_deterministic(hf_backend: Any, plan_constraint: OutputConstraint) -> None:
    request = planning_request(plan_constraint)
    first, second = hf_backend.generate(request), hf_backend.generate(request)
    assert first.validation_error is None, first.text
    assert first.finish_reason == "stop"
    assert first.parsed is not None and first.parsed.value["actions"][0]["target_object_id"] in IDS
    assert second.text == first.text


def test_kv_cache_prefix_is_reused_and_changes_nothing(hf_backend: Any) -> None:
    request = planning_request(None, SCENES[1], max_tokens=24)
    hf_backend.reset()
    cold = hf_backend.generate(request)
    warm = hf_backend.generate(request)
    assert cold.prompt_tokens_reused == 0
    assert warm.prompt_tokens_reused == warm.prompt_tokens - 1
    assert warm.text == cold.text


def test_conversion_is_cached_under_nlap_home(hf_backend: Any) -> None:
    from nlap_local.backends.catalog import get_entry

    folder = converted_dir(get_entry(hf_backend.model_id))
    assert (folder / MARKER).is_file()
    assert any(folder.glob("*.safetensors"))


def test_an_hf_folder_loads_with_its_own_chat_template(hf_backend: Any) -> None:
    from nlap_local.backends.catalog import get_entry
    from nlap_local.backends.hf import TransformersBackend

    folder = TransformersBackend.from_folder(converted_dir(get_entry(hf_backend.model_id)))
    request = planning_request(None, max_tokens=12)
    assert folder.chat_format.render(request.messages) == hf_backend.chat_format.render(request.messages)
    assert folder.generate(request).text == hf_backend.generate(request).text
    folder.close()
