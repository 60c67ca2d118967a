"""HTTP backend against a real llama-cpp-python server, and against a small misbehaving local server."""

from __future__ import annotations

import contextlib
import json
import socket
import subprocess
import sys
import threading
import urllib.request
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, ClassVar

import pytest

from nlap_local.backends.check import check_backend
from nlap_local.backends.constraint import OutputConstraint, ReasoningPrefix
from nlap_local.backends.errors import ConstraintError, HttpBackendError
from nlap_local.backends.fetch import require_cached
from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend
from nlap_local.backends.options import machine_threads
from nlap_local.benchmarks.backends import plan_schema
from tests.waiting import wait_for

from .backend_helpers import IDS, planning_request, require_module


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def llama_server(default_model: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """`python -m llama_cpp.server` with the default GGUF on 127.0.0.1, for this module's tests."""
    require_module("llama_cpp")
    require_module("uvicorn")
    model = require_cached(default_model)
    port = free_port()
    log = tmp_path_factory.mktemp("llama-server") / "stderr.txt"
    with log.open("wb") as stderr:  # a file, not a pipe: nobody reads it while the server runs
        process = subprocess.Popen([sys.executable, "-m", "llama_cpp.server", "--model", str(model), "--host",
                                    "127.0.0.1", "--port", str(port), "--n_threads", str(machine_threads()),
                                    "--n_threads_batch", str(machine_threads()), "--n_ctx", "2048",
                                    "--verbose", "false"], stdout=subprocess.DEVNULL, stderr=stderr)
    base = f"http://127.0.0.1:{port}/v1"

    def answers() -> bool:
        if process.poll() is not None:
            pytest.fail(f"llama_cpp.server exited with {process.returncode}: {log.read_bytes()[-500:]!r}")
        try:
            urllib.request.urlopen(base + "/models", timeout=5).read()
        except OSError:
            return False
        return True

    try:
        wait_for(answers, 300, "llama_cpp.server to answer on " + base)
        yield base
    finally:
        process.terminate()
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def test_gbnf_dialect_gives_valid_deterministic_plans(llama_server: str, plan_constraint: OutputConstraint) -> None:
    backend = OpenAIHttpBackend(HttpConfig(llama_server, "smollm2", dialect="gbnf"))
    request = planning_request(plan_constraint)
    # The server keeps the KV prefix of its last prompt, and a cold prefix gives slightly different
    # logits than a warm one (batch of one vs many), so determinism is asserted between two warm calls.
    backend.generate(request)
    first, second = backend.generate(request), backend.generate(request)
    assert first.validation_error is None, first.text
    assert first.parsed is not None and first.parsed.value["actions"][0]["target_object_id"] in IDS
    assert first.prompt_tokens > 0 and first.completion_tokens > 0
    assert second.text == first.text


def test_gbnf_backend_passes_check_backend(llama_server: str) -> None:
    report = check_backend(OpenAIHttpBackend(HttpConfig(llama_server, "smollm2", dialect="gbnf")))
    assert report.ok, str(report)
    assert report.capabilities is not None and report.capabilities.constraint == "gbnf"
    assert report.result("free_reasoning").status == "pass"


def test_gbnf_dialect_with_free_reasoning(llama_server: str) -> None:
    constraint = OutputConstraint.from_schema(plan_schema(IDS, 1), reasoning=ReasoningPrefix(max_chars=100))
    backend = OpenAIHttpBackend(HttpConfig(llama_server, "smollm2", dialect="gbnf"))
    completion = backend.generate(planning_request(constraint, max_tokens=200))
    assert completion.validation_error is None, completion.text
    assert completion.parsed is not None and len(completion.parsed.reasoning) <= 100


def test_json_object_dialect_is_validated(llama_server: str, plan_constraint: OutputConstraint) -> None:
    # llama-cpp-python converts the schema itself and drops integer bounds: the reply is JSON of the
    # right shape, and any coordinate out of range is caught by the validation, never passed on.
    backend = OpenAIHttpBackend(HttpConfig(llama_server, "smollm2", dialect="json_object"))
    completion = backend.generate(planning_request(plan_constraint))
    assert completion.validation_kind in (None, "schema"), completion.text
    assert isinstance(json.loads(completion.text)["actions"], list)


def test_llama_cpp_python_server_refuses_json_schema(llama_server: str, plan_constraint: OutputConstraint) -> None:
    backend = OpenAIHttpBackend(HttpConfig(llama_server, "smollm2", dialect="json_schema", max_retries=1,
                                           backoff_s=0.01))
    with pytest.raises(HttpBackendError) as caught:
        backend.generate(planning_request(plan_constraint))
    assert caught.value.kind == "server_error" and caught.value.status == 500 and caught.value.attempts == 2


def test_json_dialects_cannot_express_free_reasoning() -> None:
    constraint = OutputConstraint.from_schema(plan_schema(IDS), reasoning=ReasoningPrefix())
    backend = OpenAIHttpBackend(HttpConfig("http://127.0.0.1:9/v1", "m", dialect="json_object"))
    with pytest.raises(ConstraintError, match="gbnf"):
        backend.generate(planning_request(constraint))


class Misbehaving(BaseHTTPRequestHandler):
    """Answers by path: /fail500, /garbage, /flaky (500 once, then a reply), /hang (nothing until `release` is
    set, then closes), /bad400, /notchat."""

    hits: ClassVar[dict[str, int]] = {}
    release: ClassVar[threading.Event] = threading.Event()
    reply: ClassVar[dict[str, Any]] = {"choices": [{"message": {"role": "assistant", "content": '{"answer": "yes"}'}, "finish_reason": "stop"}],
             "usage": {"prompt_tokens": 7, "completion_tokens": 5}}

    def do_POST(self) -> None:
        self.rfile.read(int(self.headers.get("Content-Length", 0)))
        mode = self.path.split("/")[1]
        Misbehaving.hits[mode] = Misbehaving.hits.get(mode, 0) + 1
        if mode == "hang":
            Misbehaving.release.wait()
            return
        if mode == "fail500" or (mode == "flaky" and Misbehaving.hits[mode] == 1):
            self._send(500, b'{"error": "boom"}')
        elif mode == "bad400":
            self._send(400, b'{"error": "bad request"}')
        elif mode == "garbage":
            self._send(200, b"<html>surprise</html>")
        elif mode == "notchat":
            self._send(200, b'{"hello": "world"}')
        else:
            self._send(200, json.dumps(self.reply).encode())

    def _send(self, status: int, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        with contextlib.suppress(BrokenPipeError):  # the client gave up (timeout test)
            self.wfile.write(body)

    def log_message(self, *args: Any) -> None:
        pass


@pytest.fixture(scope="module")
def bad_server() -> Iterator[str]:
    server = ThreadingHTTPServer(("127.0.0.1", 0), Misbehaving)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    Misbehaving.release.set()
    server.shutdown()
    server.server_close()


YES_NO = OutputConstraint.from_schema({"type": "object", "properties": {"answer": {"enum": ["yes", "no"]}},
                                       "required": ["answer"]})


def backend_for(base: str, **config: Any) -> OpenAIHttpBackend:
    return OpenAIHttpBackend(HttpConfig(base + "/v1", "m", dialect="json_object", backoff_s=0.01, **config))


@pytest.mark.parametrize("mode, kind, status, attempts", [
    ("fail500", "server_error", 500, 3),
    ("bad400", "client_error", 400, 1),
    ("garbage", "bad_response", None, 1),
    ("notchat", "bad_response", None, 1),
])
def test_failures_are_classified(bad_server: str, mode: str, kind: str, status: int | None, attempts: int) -> None:
    Misbehaving.hits.clear()
    with pytest.raises(HttpBackendError) as caught:
        backend_for(f"{bad_server}/{mode}", max_retries=2).generate(planning_request(YES_NO))
    assert caught.value.kind == kind
    assert caught.value.status == status
    assert Misbehaving.hits[mode] == attempts


def test_a_transient_500_is_retried(bad_server: str) -> None:
    Misbehaving.hits.clear()
    completion = backend_for(f"{bad_server}/flaky", max_retries=2).generate(planning_request(YES_NO))
    assert completion.parsed is not None and completion.parsed.value == {"answer": "yes"}
    assert Misbehaving.hits["flaky"] == 2 and completion.prompt_tokens == 7


def test_timeout_is_classified_and_not_retried(bad_server: str) -> None:
    # the server never answers, so only the client's deadline can end the call, however loaded the machine
    Misbehaving.hits.clear()
    Misbehaving.release.clear()
    try:
        with pytest.raises(HttpBackendError) as caught:
            backend_for(f"{bad_server}/hang", timeout_s=0.3, max_retries=2).generate(planning_request(YES_NO))
    finally:
        Misbehaving.release.set()
    assert caught.value.kind == "timeout" and caught.value.attempts == 1
    assert "within 0.3 s" in str(caught.value)
    wait_for(lambda: "hang" in Misbehaving.hits, what="the server to count the request")
    assert Misbehaving.hits["hang"] == 1


def test_refused_connection_is_retried_then_classified() -> None:
    backend = backend_for(f"http://127.0.0.1:{free_port()}", max_retries=2)
    with pytest.raises(HttpBackendError) as caught:
        backend.generate(planning_request(YES_NO))
    assert caught.value.kind == "connection" and caught.value.attempts == 3
    assert "gave up after 3 attempts" in str(caught.value)


def test_api_key_is_sent_but_never_shown(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NLAP_OPENAI_BASE_URL", "http://127.0.0.1:1/v1")
    monkeypatch.setenv("NLAP_OPENAI_API_KEY", "sk-secret-123")
    config = HttpConfig.from_env("some-model")
    assert config.api_key == "sk-secret-123"
    assert "sk-secret" not in repr(config)
