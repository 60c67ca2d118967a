"""A local server that speaks OpenAI's chat API with image parts, answering with a transformers VLM in-process.

It reads what real vision servers read (content parts of type `image_url` with base64 PNG data URLs, and a
`response_format` JSON schema), decodes the pictures and runs the kit's transformers vision backend under that
schema, so the vlm describer's HTTP path is tested end to end against a model that really sees the pictures.
"""

from __future__ import annotations

import base64
import contextlib
import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.backends.hf_vision import TransformersVisionBackend
from nlap_local.backends.protocol import GenerationRequest, ImagePart, Message, Sampling, TextPart

DATA_URL = "data:image/png;base64,"


class VisionServer(ThreadingHTTPServer):
    """Serves one model as `name`; `bodies` keeps every chat request's JSON body for the tests to read."""

    def __init__(self, backend: TransformersVisionBackend, name: str) -> None:
        super().__init__(("127.0.0.1", 0), _Handler)
        self.backend, self.name = backend, name
        self.bodies: list[dict[str, Any]] = []
        self.lock = threading.Lock()  # one decode at a time, as a one-slot server

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/v1"

    def answer(self, body: dict[str, Any]) -> dict[str, Any]:
        messages = tuple(Message(m["role"], _content(m["content"])) for m in body["messages"])
        fmt = body.get("response_format") or {}
        constraint = (OutputConstraint.from_schema(fmt["json_schema"]["schema"], name=fmt["json_schema"]["name"])
                      if fmt.get("type") == "json_schema" else None)
        sampling = Sampling(temperature=float(body.get("temperature", 0.0)), max_tokens=int(body["max_tokens"]),
                            seed=int(body.get("seed", 0)))
        with self.lock:
            completion = self.backend.generate(GenerationRequest(messages, constraint, sampling))
        return {"id": "chatcmpl-local", "object": "chat.completion", "model": self.name,
                "choices": [{"index": 0, "finish_reason": completion.finish_reason,
                             "message": {"role": "assistant", "content": completion.text}}],
                "usage": {"prompt_tokens": completion.prompt_tokens, "completion_tokens": completion.completion_tokens}}


def _content(content: str | list[dict[str, Any]]) -> str | tuple[TextPart | ImagePart, ...]:
    if isinstance(content, str):
        return content
    parts: list[TextPart | ImagePart] = []
    for part in content:
        if part["type"] == "text":
            parts.append(TextPart(part["text"]))
        elif part["type"] == "image_url" and part["image_url"]["url"].startswith(DATA_URL):
            parts.append(ImagePart(base64.b64decode(part["image_url"]["url"][len(DATA_URL):], validate=True)))
        else:
            raise ValueError(f"unsupported content part {part.get('type')!r}")
    return tuple(parts)


class _Handler(BaseHTTPRequestHandler):
    server: VisionServer

    def do_GET(self) -> None:
        if self.path.rstrip("/") != "/v1/models":
            self._send(404, {"error": {"message": "not found"}})
            return
        self._send(200, {"object": "list", "data": [{"id": self.server.name, "object": "model", "owned_by": "vllm"}]})

    def do_POST(self) -> None:
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        if self.path != "/v1/chat/completions" or body.get("model") != self.server.name:
            self._send(404, {"error": {"message": f"no model {body.get('model')!r} at {self.path}"}})
            return
        self.server.bodies.append(body)
        try:
            self._send(200, self.server.answer(body))
        except (KeyError, ValueError) as exc:
            self._send(400, {"error": {"message": str(exc)}})

    def _send(self, status: int, payload: dict[str, Any]) -> None:
        data = json.dumps(payload).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, *args: Any) -> None:
        pass


@contextlib.contextmanager
def vision_server(backend: TransformersVisionBackend, name: str = "tiny-vlm") -> Iterator[VisionServer]:
    """The server, answering on a free port of 127.0.0.1 until the block ends."""
    server = VisionServer(backend, name)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()
