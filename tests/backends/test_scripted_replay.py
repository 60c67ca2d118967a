"""Scripted backend and replay cache: deterministic replies, validation, record and offline replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.errors import BackendError, ReplayMissError
from nlap_local.backends.protocol import Backend, GenerationRequest, Sampling
from nlap_local.backends.replay import ReplayBackend
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.benchmarks.backends import plan_schema

PLAN = {"actions": [{"action_type": "sweep", "target_object_id": 5, "rotation": 0,
                     "from": {"x": 10, "y": 20}, "to": {"x": 30, "y": 40}}]}
CONSTRAINT = OutputConstraint.from_schema(plan_schema([3, 5]))


def ask(text: str, constraint: OutputConstraint | None = CONSTRAINT) -> GenerationRequest:
    return GenerationRequest.chat(text, system="sys", constraint=constraint)


def test_fixed_replies_in_order_then_exhausted() -> None:
    backend = ScriptedBackend([json.dumps(PLAN), "not json"])
    assert isinstance(backend, Backend)
    good, bad = backend.generate(ask("a")), backend.generate(ask("b"))
    assert good.parsed is not None and good.parsed.value == PLAN
    assert bad.parsed is None and bad.validation_kind == "invalid_json"
    with pytest.raises(BackendError, match="ran out"):
        backend.generate(ask("c"))
    assert [r.messages[-1].content for r in backend.requests] == ["a", "b", "c"]


def test_callable_replies_and_length_cut() -> None:
    backend = ScriptedBackend(lambda request: "word " * 10)
    completion = backend.generate(GenerationRequest.chat("x", sampling=Sampling(max_tokens=3)))
    assert completion.text == "word word word" and completion.finish_reason == "length"


def test_record_then_replay_offline(tmp_path: Path) -> None:
    live = ScriptedBackend(lambda request: json.dumps(PLAN), model_id="m1")
    recorder = ReplayBackend(live, tmp_path, mode="record")
    original = recorder.generate(ask("put it"))
    assert not original.replayed
    offline = ReplayBackend(None, tmp_path, mode="replay", backend_name="scripted", model_id="m1", model_sha256="")
    again = offline.generate(ask("put it"))
    assert again.replayed and again.text == original.text and again.parsed == original.parsed
    with pytest.raises(ReplayMissError):
        offline.generate(ask("put it somewhere else"))


def test_key_covers_backend_model_and_full_request(tmp_path: Path) -> None:
    replay = ReplayBackend(ScriptedBackend(["x"], model_id="m1"), tmp_path)
    base = replay.path_for(ask("a"))
    assert replay.path_for(ask("a")) == base
    assert replay.path_for(ask("b")) != base
    assert replay.path_for(ask("a", constraint=None)) != base
    assert replay.path_for(GenerationRequest(ask("a").messages, CONSTRAINT, Sampling(seed=1))) != base
    other_model = ReplayBackend(ScriptedBackend(["x"], model_id="m1"), tmp_path, mode="auto")
    other_model.model_sha256 = "f" * 64
    assert other_model.path_for(ask("a")) != base


def test_auto_mode_generates_once(tmp_path: Path) -> None:
    live = ScriptedBackend([json.dumps(PLAN)])  # a second live call would run out of replies
    replay = ReplayBackend(live, tmp_path, mode="auto")
    first, second = replay.generate(ask("q")), replay.generate(ask("q"))
    assert not first.replayed and second.replayed and first.text == second.text
