"""The real default model writes a CaP program under the program grammar in both llguidance backends."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.protocol import Sampling
from nlap_local.policy.cap.planner import program_constraint
from nlap_local.policy.execute import REASONS
from nlap_local.policy.nlap import PlannerConfig

pytestmark = [pytest.mark.slow]

EPISODE = ("visual_manipulation", "L1", 0)
CONFIG = PlannerConfig("cap-cot", sampling=Sampling(max_tokens=160))


@pytest.fixture(scope="module")
def grammar() -> Any:
    import llguidance

    from tests.policy.test_cap_grammar import ByteVocabulary, Checker

    tokenizer = llguidance.LLTokenizer(llguidance.TokenizerWrapper(ByteVocabulary()))
    return Checker(llguidance, tokenizer, program_constraint().grammar)


@pytest.fixture(scope="module", params=["llama_cpp", "transformers"])
def backend(request: pytest.FixtureRequest, default_model: ModelEntry) -> Iterator[Any]:
    from nlap_local.backends.factory import load_backend

    loaded = load_backend(default_model.id, request.param)
    yield loaded
    loaded.close()


def test_the_program_grammar_holds_while_decoding(backend: Any, grammar: Any) -> None:
    from nlap_local.eval.rollout import run_episode

    run = run_episode(*EPISODE, backend, CONFIG)
    text = run.result.completion.text
    assert run.constraint == {"enforced_by": "llguidance", "rules": "none", "grammar": "program"}
    matcher, taken, length = grammar.fed(text)
    assert taken == length  # every byte the model wrote continues a program of the grammar
    assert text.startswith("#")  # the reasoning comes first, as the grammar requires
    if run.result.completion.finish_reason == "stop":
        assert matcher.is_accepting()
    assert run.outcome.reason is None or run.outcome.reason in REASONS
    assert run.result.program is not None and run.result.program["status"] in ("ok", "program_rejected",
                                                                             "program_error")
    if run.result.completion.backend == "llama_cpp":  # transformers' greedy repeat is test_hf_backend's (25 s here)
        again = run_episode(*EPISODE, backend, CONFIG)
        assert again.result.completion.text == text  # greedy and deterministic
