"""A stub chat-completions server (stdlib http.server, no model) that misbehaves on cue, one script step a request."""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


def chat_reply(content: Any) -> bytes:
    return json.dumps({"choices": [{"message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
                       "usage": {"prompt_tokens": 7, "completion_tokens": 5}}).encode()


class FaultStub(ThreadingHTTPServer):
    """The stub; each request takes the next step of its script. Steps: "ok", "ok:<content>", "raw:<body>",
    "garbage", "status:<code>[:<retry-after>]" (its body echoes the request's Authorization header, as careless
    servers do), "drop" (close without answering), "trickle_headers", "endless_body" (a chunked body that never
    ends), "huge" (a 20 MiB body). After the script: "ok"."""

    daemon_threads = True

    def __init__(self, script: list[str]) -> None:
        super().__init__(("127.0.0.1", 0), _StubHandler)
        self.script = list(script)
        self.seen: list[str] = []  # the step each request got
        self.authorizations: list[str] = []
        self.bodies: list[dict[str, Any]] = []  # each request's JSON body (None when it was not JSON)
        self.stopping = threading.Event()
        self.hung_up = threading.Event()  # a client closed the connection while a step was still sending
        self._lock = threading.Lock()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/v1"

    def next_step(self) -> str:
        with self._lock:
            step = self.script.pop(0) if self.script else "ok"
            self.seen.append(step)
            return step


@contextlib.contextmanager
def fault_stub(script: list[str]) -> Iterator[FaultStub]:
    """A FaultStub on 127.0.0.1 running `script`, serving from a thread until the block ends."""
    stub = FaultStub(script)
    thread = threading.Thread(target=stub.serve_forever, daemon=True)
    thread.start()
    try:
        yield stub
    finally:
        stub.stopping.set()
        stub.shutdown()
        stub.server_close()



class _StubHandler(BaseHTTPRequestHandler):
    server: FaultStub
    protocol_version = "HTTP/1.1"

    def do_POST(self) -> None:
        body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
        try:
            self.server.bodies.append(json.loads(body))
        except ValueError:
            self.server.bodies.append(None)
        self.server.authorizations.append(self.headers.get("Authorization", ""))
        step = self.server.next_step()
        kind, _, arg = step.partition(":")
        with contextlib.suppress(BrokenPipeError, ConnectionResetError):
            getattr(self, f"_{kind}")(arg)

    def _ok(self, content: str) -> None:
        self._send(200, chat_reply(content or '{"answer": "yes"}'))

    def _raw(self, body: str) -> None:
        self._send(200, body.encode())

    def _garbage(self, _: str) -> None:
        self._send(200, b"<html>surprise</html>")

    def _status(self, arg: str) -> None:
        code, _, wait = arg.partition(":")
        body = json.dumps({"error": "nope", "you_sent": self.headers.get("Authorization", "")}).encode()
        self._send(int(code), body, {"Retry-After": wait} if wait else {})

    def _drop(self, _: str) -> None:
        self.close_connection = True

    def _trickle_headers(self, _: str) -> None:
        self.wfile.write(b"HTTP/1.1 200 OK\r\nX-Slow: ")
        self._drip(b"a", 0.05)

    def _endless_body(self, _: str) -> None:
        self.wfile.write(b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n")
        self._drip(b"1\r\n \r\n", 0.02)

    def _huge(self, _: str) -> None:
        size = 20 << 20
        self.wfile.write(f"HTTP/1.1 200 OK\r\nContent-Length: {size}\r\n\r\n".encode())
        block = b" " * (1 << 20)
        for _ in range(size >> 20):
            self.wfile.write(block)

    def _drip(self, piece: bytes, every: float) -> None:
        """Send `piece` every `every` seconds until the client hangs up or the stub stops: truly forever."""
        assert isinstance(self.server, FaultStub)
        while not self.server.stopping.is_set():
            try:
                self.wfile.write(piece)
                self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError):
                self.server.hung_up.set()
                break
            self.server.stopping.wait(every)
        self.close_connection = True

    def _send(self, status: int, body: bytes, headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        for name, value in (headers or {}).items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: Any) -> None:
        pass
