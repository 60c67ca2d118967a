"""The HTTP backend's `generate_stream` against a real local HTTP server that takes its time: K requests in
flight at once, each completion for its own request, requests drawn only when one can start, and a failed
request's error in its place (a fatal one ends the stream)."""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from nlap_local.backends.errors import HttpBackendError
from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend
from nlap_local.backends.protocol import Completion, GenerationRequest, Sampling, stream_completions

from .fault_server import chat_reply


class SlowEcho(ThreadingHTTPServer):
    """Answers each chat completion after `delay` s with "echo: <last message>"; counts requests in flight.
    A message "fail:<code>" is answered with that HTTP status."""

    daemon_threads = True

    def __init__(self, delay: float) -> None:
        super().__init__(("127.0.0.1", 0), _EchoHandler)
        self.delay = delay
        self.in_flight = self.most_in_flight = 0
        self.lock = threading.Lock()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/v1"


class _EchoHandler(BaseHTTPRequestHandler):
    server: SlowEcho

    def log_message(self, *args: object) -> None:
        """Quiet."""

    def do_POST(self) -> None:
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        content = body["messages"][-1]["content"]
        with self.server.lock:
            self.server.in_flight += 1
            self.server.most_in_flight = max(self.server.most_in_flight, self.server.in_flight)
        time.sleep(self.server.delay)
        with self.server.lock:
            self.server.in_flight -= 1
        if content.startswith("fail:"):
            self.send_response(int(content.split(":")[1]))
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        reply = chat_reply(f"echo: {content}")
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(reply)))
        self.end_headers()
        self.wfile.write(reply)


@contextlib.contextmanager
def slow_echo(delay: float = 0.3) -> Iterator[SlowEcho]:
    server = SlowEcho(delay)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()


def backend(server: SlowEcho, sequences: int) -> OpenAIHttpBackend:
    config = HttpConfig(server.base_url, "m", dialect="none", max_retries=0, timeout_s=30)
    return OpenAIHttpBackend(config, sequences=sequences)


def ask(text: str) -> GenerationRequest:
    return GenerationRequest.chat(text, sampling=Sampling(max_tokens=8))


def test_k_requests_are_in_flight_at_once_and_each_gets_its_own_answer() -> None:
    with slow_echo() as server:
        drawn: list[int] = []

        def lazily() -> Iterator[GenerationRequest]:
            for i in range(7):
                drawn.append(i)
                yield ask(f"request {i}")

        clock = time.perf_counter()
        answers = dict(stream_completions(backend(server, 3), lazily()))
        wall = time.perf_counter() - clock
    assert server.most_in_flight == 3
    assert sorted(answers) == list(range(7))
    for index, completion in answers.items():
        assert isinstance(completion, Completion) and completion.text == f"echo: request {index}"
    assert wall < 7 * server.delay  # overlapped: 3 rounds of 0.3 s, not 7


def test_requests_are_drawn_only_when_a_slot_is_free() -> None:
    with slow_echo() as server:
        drawn: list[int] = []

        def lazily() -> Iterator[GenerationRequest]:
            for i in range(5):
                drawn.append(i)
                yield ask(f"request {i}")

        stream = stream_completions(backend(server, 2), lazily())
        next(stream)
        assert drawn == [0, 1]
        assert len(list(stream)) == 4 and drawn == [0, 1, 2, 3, 4]


def test_a_failed_request_takes_its_place_and_a_fatal_one_ends_the_stream() -> None:
    with slow_echo(0.05) as server:
        answers = dict(stream_completions(backend(server, 2), [ask("a"), ask("fail:500"), ask("b")]))
        assert isinstance(answers[1], HttpBackendError) and answers[1].kind == "server_error"
        assert [answers[0].text, answers[2].text] == ["echo: a", "echo: b"]  # type: ignore[union-attr]
        with pytest.raises(HttpBackendError) as fatal:
            list(stream_completions(backend(server, 2), [ask("a"), ask("fail:401"), ask("b")]))
        assert fatal.value.fatal


def test_one_sequence_is_one_request_at_a_time() -> None:
    with slow_echo(0.05) as server:
        answers = list(stream_completions(backend(server, 1), [ask(str(i)) for i in range(3)]))
    assert server.most_in_flight == 1 and [i for i, _ in answers] == [0, 1, 2]
