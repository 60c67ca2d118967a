"""`check_backend` itself: each broken promise of a backend fails the check that covers it, with a reason."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pytest

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.check import check_backend, default_requests
from nlap_local.backends.check_report import BackendCheckError
from nlap_local.backends.constraint import ParsedOutput
from nlap_local.backends.errors import BackendError
from nlap_local.backends.protocol import Completion, GenerationRequest, LocalBackend
from nlap_local.backends.scripted import ScriptedBackend

YES = json.dumps({"answer": "yes"})
Tamper = Callable[[Completion, GenerationRequest], Completion]


def answer(request: GenerationRequest) -> str:
    return YES if request.constraint else "Hello, robot."


class Broken(ScriptedBackend):
    """A scripted backend that breaks one promise: `tamper` rewrites each completion, `caps` replaces its claims."""

    def __init__(self, tamper: Tamper | None = None, caps: Capabilities | None = None,
                 replies: Callable[[GenerationRequest], str] = answer, model_id: str = "scripted") -> None:
        super().__init__(replies, model_id=model_id)
        self._tamper = tamper
        if caps is not None:
            self.capabilities = caps

    def generate(self, request: GenerationRequest) -> Completion:
        completion = super().generate(request)
        return self._tamper(completion, request) if self._tamper else completion


class FakeLocal(Broken):
    """The scripted backend with the LocalBackend surface: words as tokens, a reset that forgets nothing."""

    def __init__(self, extra_tokens: int = 0, fast_forward: bool = False, sha256: str = "a" * 64,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.model_sha256 = sha256
        self.fast_forward = fast_forward
        self.threads = 1
        self._extra = extra_tokens

    def tokenize_prompt(self, request: GenerationRequest) -> list[int]:
        return list(range(sum(len(m.text.split()) for m in request.messages) + self._extra))

    def reset(self) -> None:
        """Nothing is kept between requests."""


def changing(request: GenerationRequest) -> str:
    return json.dumps({"answer": next(ANSWERS)}) if request.constraint else "Hello."


ANSWERS = itertools.cycle(["yes", "no"])
CASES: list[tuple[str, Broken, str, str]] = [
    ("changing greedy text", Broken(replies=changing), "deterministic", "gave"),
    ("reused > prompt", Broken(lambda c, _: replace(c, prompt_tokens_reused=c.prompt_tokens + 1)),
     "counts_and_timings", "prompt_tokens_reused"),
    ("negative time", Broken(lambda c, _: replace(c, decode_seconds=-0.5)), "counts_and_timings", "decode_seconds"),
    ("nan time", Broken(lambda c, _: replace(c, prefill_seconds=float("nan"))), "counts_and_timings", "prefill_seconds"),
    ("wrong backend name", Broken(lambda c, _: replace(c, backend="other")), "counts_and_timings", "'other'"),
    ("forced without fast-forward", Broken(lambda c, _: replace(c, forced_tokens=1)), "counts_and_timings",
     "fast_forward"),
    ("claims token ids, returns none", Broken(caps=Capabilities(token_ids=True, deterministic=True)), "token_ids",
     "0 token_ids"),
    ("unclaimed token ids", Broken(lambda c, _: replace(c, token_ids=(1, 2))), "token_ids", "capabilities.token_ids"),
    ("token ids do not match the count", Broken(lambda c, _: replace(c, token_ids=(1,) * (c.completion_tokens + 2)),
                                                Capabilities(token_ids=True, deterministic=True)),
     "token_ids", "token_ids for"),
    ("enforced but invalid", Broken(caps=Capabilities(constraint="llguidance", free_reasoning=True),
                                    replies=lambda r: "not json"), "constrained_output", "fails it"),
    ("parsed without validating", Broken(lambda c, r: replace(c, parsed=ParsedOutput("", {"answer": "no"}))
                                         if r.constraint else c), "constrained_output", "disagree"),
    ("invalid and unexplained", Broken(lambda c, r: replace(c, parsed=None) if r.constraint else c),
     "constrained_output", "exactly one"),
    ("parsed on free text", Broken(lambda c, r: c if r.constraint else replace(c, parsed=ParsedOutput("", 1))),
     "free_output", "neither"),
    ("claims reuse, reuses nothing", Broken(caps=Capabilities(prefix_reuse=True, deterministic=True)), "prefix_reuse",
     "reused no prompt tokens"),
    ("claims seeds, ignores them", Broken(caps=Capabilities(seeded_sampling=True, deterministic=True),
                                          replies=lambda r: YES if r.constraint else str(next(ANSWERS))),
     "seeded_sampling", "seed 7"),
    ("loosens a constraint it cannot express", Broken(caps=Capabilities(constraint="json_object")), "free_reasoning",
     "did not raise ConstraintError"),
    ("a local backend whose tokenizer disagrees", FakeLocal(extra_tokens=1), "local_surface", "tokenize_prompt gave"),
    ("fast-forward on without the capability", FakeLocal(fast_forward=True), "local_surface", "fast_forward is on"),
    ("drops pictures it cannot read", Broken(caps=Capabilities(deterministic=True)), "images",
     "never drop a picture"),
    ("claims pictures, answers them badly", Broken(replies=lambda r: "not json" if r.messages[-1].images else answer(r)),
     "images", "does not validate"),
    ("no model id", Broken(model_id=""), "identity", "model_id"),
    ("a local backend without its weights' sha256", FakeLocal(sha256=""), "identity", "sha256"),
]


@pytest.mark.parametrize("backend, check, reason", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_broken_promise_fails_its_check(backend: Broken, check: str, reason: str) -> None:
    report = check_backend(backend)
    assert not report.ok
    result = report.result(check)
    assert result.status == "fail" and reason in result.reason, str(report)


def test_the_fakes_pass_unbroken() -> None:
    """The controls for the cases above: without their flaw the same fakes pass every check."""
    scripted = check_backend(Broken())
    assert scripted.ok, str(scripted)
    local = FakeLocal()
    assert isinstance(local, LocalBackend)
    report = check_backend(local)
    assert report.ok and report.result("local_surface").status == "pass", str(report)


def test_a_backend_without_capabilities_is_reported() -> None:
    class Bare:
        name, model_id, model_sha256 = "bare", "m", ""

        def generate(self, request: GenerationRequest) -> Completion:
            return ScriptedBackend(answer, model_id="m").generate(request)

        def close(self) -> None:
            """Nothing to free."""

    report = check_backend(Bare())  # type: ignore[arg-type]
    assert report.capabilities is None
    assert report.result("capabilities").status == "fail"
    assert "not in ids.BACKEND_IDS" in report.result("identity").reason


def test_close_must_be_idempotent() -> None:
    class ClosesOnce(Broken):
        closed = False

        def close(self) -> None:
            if self.closed:
                raise RuntimeError("already closed")
            self.closed = True

    report = check_backend(ClosesOnce())
    assert report.result("close").status == "fail" and "already closed" in report.result("close").reason
    kept = check_backend(ClosesOnce(), close=False)
    assert kept.ok and kept.result("close").status == "skip"


def test_a_failing_generate_is_a_reason_not_a_crash() -> None:
    report = check_backend(ScriptedBackend([YES, YES]))  # runs out of replies at the free request
    assert report.result("free_output").status == "fail"
    assert "ran out of replies" in report.result("free_output").reason


def test_raise_for_failures_carries_the_report() -> None:
    check_backend(Broken()).raise_for_failures()  # a passing report does not raise
    with pytest.raises(BackendCheckError) as caught:
        check_backend(Broken(caps=Capabilities(prefix_reuse=True, images=True))).raise_for_failures()
    assert isinstance(caught.value, BackendError)
    assert "FAIL  prefix_reuse" in str(caught.value) and "Fix the failed checks (prefix_reuse)" in str(caught.value)


def test_requests_must_fit_the_checks() -> None:
    constrained, free = default_requests()
    with pytest.raises(ValueError, match="constraint"):
        check_backend(Broken(), constrained=free)
    with pytest.raises(ValueError, match="constraint"):
        check_backend(Broken(), free=constrained)
    with pytest.raises(ValueError, match="greedy"):
        check_backend(Broken(), free=replace(free, sampling=replace(free.sampling, temperature=0.5)))
