"""HTTP backend faults against a stub server (no model): deadlines, size caps, 429s, odd bodies, the key kept out."""

from __future__ import annotations

import json
import time
from typing import Any

import pytest

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.errors import BackendError, HttpBackendError
from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend

from .backend_helpers import planning_request
from .fault_server import chat_reply, fault_stub

KEY = "sk-nlap-test-0123456789"
YES_NO = OutputConstraint.from_schema({"type": "object", "properties": {"answer": {"enum": ["yes", "no"]}},
                                       "required": ["answer"]})


def backend(base_url: str, **config: Any) -> OpenAIHttpBackend:
    settings: dict[str, Any] = {"dialect": "json_object", "backoff_s": 0.01, "api_key": KEY, **config}
    return OpenAIHttpBackend(HttpConfig(base_url, "m", **settings))


def failure(script: list[str], **config: Any) -> tuple[HttpBackendError, float, list[str]]:
    with fault_stub(script) as stub:
        clock = time.monotonic()
        with pytest.raises(HttpBackendError) as caught:
            backend(stub.base_url, **config).generate(planning_request(YES_NO))
        return caught.value, time.monotonic() - clock, stub.seen


@pytest.mark.parametrize("step", ["trickle_headers", "endless_body"])
def test_a_server_that_never_finishes_hits_the_total_deadline(step: str) -> None:
    # every read gets a byte well within the socket timeout, and the stub sends until the client hangs up:
    # only the client's total deadline can end this exchange
    with fault_stub([step] * 5) as stub:
        clock = time.monotonic()
        with pytest.raises(HttpBackendError) as caught:
            backend(stub.base_url, timeout_s=1.0).generate(planning_request(YES_NO))
        seconds = time.monotonic() - clock
        assert stub.hung_up.wait(120), "the client never hung up on the endless answer"
    assert caught.value.kind == "timeout" and "within 1 s" in str(caught.value)
    assert seconds >= 0.9 and stub.seen == [step]  # it waited for the deadline; a timeout is not retried


def test_a_huge_body_is_refused_without_reading_it_all() -> None:
    error, _, seen = failure(["huge"], timeout_s=120.0)  # not about time: a loaded machine must not time out
    assert error.kind == "bad_response" and "more than 16 MiB" in str(error) and seen == ["huge"]


def test_429_is_retried_after_the_servers_retry_after() -> None:
    with fault_stub(["status:429:0.3", "status:429:0.3"]) as stub:
        clock = time.monotonic()
        completion = backend(stub.base_url, max_retries=3).generate(planning_request(YES_NO))
        waited = time.monotonic() - clock
    assert completion.parsed is not None and completion.parsed.value == {"answer": "yes"}
    assert stub.seen == ["status:429:0.3", "status:429:0.3", "ok"] and waited >= 0.6


def test_persistent_429_gives_up_as_rate_limited() -> None:
    error, _, seen = failure(["status:429:0"] * 5, max_retries=2)
    assert error.kind == "rate_limited" and error.status == 429 and error.attempts == 3 and len(seen) == 3
    assert not error.fatal


def test_a_dropped_connection_is_retried_then_classified() -> None:
    error, _, seen = failure(["drop"] * 3, max_retries=2)
    assert error.kind == "connection" and error.attempts == 3 and seen == ["drop"] * 3


@pytest.mark.parametrize("code, hint", [(401, "API key"), (404, "NLAP_OPENAI_BASE_URL")])
def test_wrong_key_or_url_is_fatal_with_a_hint(code: int, hint: str) -> None:
    error, _, seen = failure([f"status:{code}"], max_retries=3)
    assert error.fatal and error.kind == "client_error" and len(seen) == 1 and hint in str(error)


def test_an_echoed_api_key_is_redacted_from_every_message() -> None:
    with fault_stub(["status:500"] * 2) as stub:
        with pytest.raises(HttpBackendError) as caught:
            backend(stub.base_url, max_retries=1).generate(planning_request(YES_NO))
        assert stub.authorizations == [f"Bearer {KEY}"] * 2  # the key was sent ...
    error = caught.value
    assert error.kind == "server_error" and "<api key>" in str(error)  # ... echoed back, and redacted
    assert KEY not in str(error) and KEY not in repr(error) and KEY not in repr(error.__cause__ or "")


def reply_with(content: Any, usage: Any) -> str:
    body = json.loads(chat_reply(content))
    body["usage"] = usage
    return "raw:" + json.dumps(body)  # json.dumps writes 1e400 as Infinity, as a sloppy server might


@pytest.mark.parametrize("usage", [{"prompt_tokens": "seven", "completion_tokens": None}, {"prompt_tokens": 1e400},
                                   "not a table"])
def test_odd_usage_numbers_read_as_zero(usage: Any) -> None:
    with fault_stub([reply_with('{"answer": "yes"}', usage)]) as stub:
        reply = backend(stub.base_url).generate(planning_request(YES_NO))
    assert reply.parsed is not None and reply.parsed.value == {"answer": "yes"}
    assert reply.prompt_tokens == 0 and reply.completion_tokens == 0


@pytest.mark.parametrize("body", [{"choices": [{"message": {"content": 42}}]}, {"choices": []},
                                  {"choices": [{"message": None}]}, [1, 2]])
def test_bodies_that_are_no_chat_completion_are_bad_responses(body: Any) -> None:
    error, _, seen = failure(["raw:" + json.dumps(body)], max_retries=3)
    assert error.kind == "bad_response" and len(seen) == 1


@pytest.mark.parametrize("value", ["soon", "0", "-1", "inf"])
def test_a_bad_timeout_setting_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv("NLAP_OPENAI_BASE_URL", "http://127.0.0.1:1/v1")
    monkeypatch.setenv("NLAP_OPENAI_TIMEOUT", value)
    with pytest.raises(BackendError, match=f"NLAP_OPENAI_TIMEOUT must be a positive number of seconds, not '{value}'"):
        HttpConfig.from_env("m")
