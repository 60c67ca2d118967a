"""The real default model (SmolLM2-135M, greedy) plans one fixed episode end to end, pinned per in-process backend."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from nlap_local.backends.catalog import DEFAULT_MODEL, ModelEntry
from nlap_local.backends.protocol import Sampling
from nlap_local.policy.nlap import PlannerConfig

pytestmark = [pytest.mark.slow]

EPISODE = ("visual_manipulation", "L1", 0)
CONFIG = PlannerConfig("cot", sampling=Sampling(max_tokens=768))

# What each backend's greedy plan for EPISODE under CONFIG (the backends' default options: llama.cpp with
# fast-forward) targets, recorded by running this file on the 2-core dev machines (git 747129f, 2026-12-16, an
# AVX-512 CPU; git 3dbbc45, 2026-12-22, an AVX2 CPU). llama.cpp's kernels are built per CPU
# (scripts/llama-cmake-args), and AVX-512 and AVX2 ones round differently, so its pin is per kernel family.
# Any change of prompt, grammar, coordinate mapping or decoding moves some of these; re-record them on purpose.
# The backends agree on the prompt and the pick point but not on where to put the block: each is pinned.
NOTHING_AT_THE_PICK = ("action 1: nothing_picked; the episode then: 0 of 1 goals achieved (nothing to pick at "
                       "(0.593, 0.006))")
LLAMA_CPP_PINNED: dict[str, dict[str, Any]] = {
    "avx512": {
        "prompt_tokens": 1586, "completion_tokens": 371,
        "actions": [{"action_type": "pick_and_place", "target_object_id": 3, "rotation": 0.0,
                     "from": {"x": 1041.0, "y": 255.0}, "to": {"x": 233.0, "y": 619.0}}],
        "table": [{"from": [0.5935, 0.0065], "to": [0.3376, -0.3953], "yaw": 0.0}],
        "reason": "nothing_picked", "detail": NOTHING_AT_THE_PICK,
    },
    "avx2": {
        "prompt_tokens": 1586, "completion_tokens": 288,
        "actions": [{"action_type": "pick_and_place", "target_object_id": 3, "rotation": 0.0,
                     "from": {"x": 1041.0, "y": 255.0}, "to": {"x": 233.0, "y": 625.0}}],
        "table": [{"from": [0.5935, 0.0065], "to": [0.3334, -0.3953], "yaw": 0.0}],
        "reason": "nothing_picked", "detail": NOTHING_AT_THE_PICK,
    },
}
TRANSFORMERS_PINNED: dict[str, Any] = {
    "prompt_tokens": 1586, "completion_tokens": 353,
    "actions": [{"action_type": "pick_and_place", "target_object_id": 3, "rotation": 0.0,
                 "from": {"x": 1041.0, "y": 255.0}, "to": {"x": 233.0, "y": 234.0}}],
    "table": [{"from": [0.5935, 0.0065], "to": [0.6083, -0.3952], "yaw": 0.0}],
    "reason": "nothing_picked", "detail": NOTHING_AT_THE_PICK,
}


def llama_kernels() -> str:
    """The kernel family scripts/llama-cmake-args builds llama.cpp with on this CPU (the script owns the rule)."""
    script = Path(__file__).resolve().parents[2] / "scripts" / "llama-cmake-args"
    args = subprocess.run(["sh", str(script)], capture_output=True, text=True, check=True).stdout.split()
    return "avx512" if "-DGGML_AVX512=ON" in args else "avx2"


def pinned_for(backend: str) -> dict[str, Any]:
    return TRANSFORMERS_PINNED if backend == "transformers" else LLAMA_CPP_PINNED[llama_kernels()]


@pytest.fixture(scope="module")
def smollm2(default_model: ModelEntry) -> Iterator[Any]:
    """SmolLM2 in llama.cpp (`default_model` pulls it first on a fresh machine)."""
    import llama_cpp  # noqa: F401  (the llama extra is part of `make test`: missing it fails, never skips)

    from nlap_local.backends.factory import load_backend

    backend = load_backend(default_model.id, "llama_cpp")
    yield backend
    backend.close()


@pytest.fixture(scope="module")
def smollm2_transformers(default_model: ModelEntry) -> Iterator[Any]:
    """SmolLM2 in transformers, converted from the same GGUF (once, into the model cache)."""
    import torch  # noqa: F401  (the hf extra is part of `make test`: missing it fails, never skips)

    from nlap_local.backends.factory import load_backend

    backend = load_backend(default_model.id, "transformers")
    yield backend
    backend.close()


def run_pinned_episode(backend: Any, **options: Any) -> Any:
    from nlap_local.eval.rollout import run_episode

    return run_episode(*EPISODE, backend, CONFIG, **options)


def assert_pinned(run: Any, backend: str) -> None:
    pinned = pinned_for(backend)
    completion, plan, outcome = run.result.completion, run.result.plan, run.outcome
    assert completion.backend == backend and completion.model == DEFAULT_MODEL
    assert completion.finish_reason == "stop" and completion.validation_error is None  # grammar-complete JSON
    assert (completion.prompt_tokens, completion.completion_tokens) == (pinned["prompt_tokens"],
                                                                        pinned["completion_tokens"])
    assert plan.valid and plan.reasoning  # reasoning first, then >= 1 action
    assert [a.to_dict() for a in plan.actions] == pinned["actions"]
    assert [s.to_dict()["table"] for s in outcome.steps] == pinned["table"]  # the plan's points on the table
    assert (outcome.success, outcome.reason, outcome.detail) == (False, pinned["reason"], pinned["detail"])


def test_smollm2_plans_and_executes_one_episode(smollm2: Any, tmp_path: Path) -> None:
    from nlap_local.eval.transcript import save_run

    run = run_pinned_episode(smollm2, frames=True)
    assert_pinned(run, "llama_cpp")
    completion = run.result.completion
    assert completion.decode_seconds > 0
    again = run_pinned_episode(smollm2)
    assert again.result.completion.text == completion.text  # greedy, with the prompt's KV prefix now warm
    json_path, gif = save_run(run, tmp_path)
    assert json.loads(json_path.read_text())["plan"]["raw_text"] == completion.text
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_transformers_plans_its_pinned_episode(smollm2_transformers: Any) -> None:
    assert_pinned(run_pinned_episode(smollm2_transformers), "transformers")
