"""Messages with pictures: the parts, their replay key, how HTTP sends them and how text-only backends refuse them."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.chat import render_template
from nlap_local.backends.errors import BackendError
from nlap_local.backends.openai_http import HttpConfig, OpenAIHttpBackend
from nlap_local.backends.protocol import GenerationRequest, ImagePart, Message, TextPart
from nlap_local.backends.scripted import ScriptedBackend
from nlap_local.perception.vlm import png_bytes

RED = png_bytes(np.full((4, 4, 3), (200, 0, 0), np.uint8))
BLUE = png_bytes(np.full((4, 4, 3), (0, 0, 200), np.uint8))
TEMPLATE = "{% for m in messages %}{{ m['role'] }}: {{ m['content'] }}\n{% endfor %}"


def picture_request(png: bytes) -> GenerationRequest:
    return GenerationRequest((Message("user", (ImagePart(png), TextPart("What is it?"))),))


def test_a_message_holds_text_and_pictures_in_order() -> None:
    message = Message("user", [TextPart("a "), ImagePart(RED), TextPart("b")])  # a list becomes a tuple
    assert isinstance(message.content, tuple)
    assert message.text == "a b" and message.images == (ImagePart(RED),)
    assert Message("user", "plain").images == () and Message("user", "plain").text == "plain"
    with pytest.raises(ValueError, match="PNG"):
        ImagePart(b"GIF89a...")
    with pytest.raises(ValueError, match="TextPart and ImagePart"):
        Message("user", ("just a string in a tuple",))  # type: ignore[arg-type]


def test_the_replay_key_tells_pictures_apart_by_their_sha256_not_their_bytes() -> None:
    red, blue = picture_request(RED), picture_request(BLUE)
    assert red.canonical_json() != blue.canonical_json()
    assert red.canonical_json() == picture_request(RED).canonical_json()
    part = red.to_dict()["messages"][0]["content"][0]
    assert part == {"type": "image", "media_type": "image/png", "sha256": ImagePart(RED).sha256}
    assert GenerationRequest.chat("hi").to_dict()["messages"] == [{"role": "user", "content": "hi"}]


def test_http_sends_pictures_as_base64_png_image_url_parts() -> None:
    backend = OpenAIHttpBackend(HttpConfig("http://127.0.0.1:9/v1", "vlm"))
    content = backend.body(picture_request(RED))["messages"][0]["content"]
    assert content[1] == {"type": "text", "text": "What is it?"}
    url = content[0]["image_url"]["url"]
    assert content[0]["type"] == "image_url" and url.startswith("data:image/png;base64,")
    assert base64.b64decode(url.split(",", 1)[1]) == RED
    assert backend.capabilities.images
    assert backend.body(GenerationRequest.chat("hi"))["messages"] == [{"role": "user", "content": "hi"}]


def test_text_only_backends_refuse_pictures_and_say_where_to_send_them() -> None:
    with pytest.raises(BackendError, match="carry pictures") as refused:
        render_template(TEMPLATE, picture_request(RED).messages, "", "")
    assert "capabilities.images" in (refused.value.hint or "")
    assert render_template(TEMPLATE, GenerationRequest.chat("hi").messages, "", "") == "user: hi\n"
    assert not Capabilities().images
    assert ScriptedBackend(["it is red"]).generate(picture_request(RED)).prompt_tokens == 3
