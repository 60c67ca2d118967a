"""Chat templates: pick one explicitly (GGUF metadata or catalog entry) and render it the way HF does."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from nlap_local.backends.catalog import ModelEntry
from nlap_local.backends.errors import BackendError
from nlap_local.backends.protocol import Message

if TYPE_CHECKING:
    import jinja2


@dataclass(frozen=True)
class ChatFormat:
    """A Jinja chat template with the token texts it refers to."""

    template: str
    bos_token: str
    eos_token: str
    origin: str  # "gguf:<path>" | "catalog:<id>" | "override"

    def render(self, messages: Sequence[Message]) -> str:
        """The prompt text for `messages`, ending with the assistant's turn opener."""
        return render_template(self.template, messages, self.bos_token, self.eos_token)


def render_template(template: str, messages: Sequence[Message], bos_token: str, eos_token: str) -> str:
    """Render like transformers' apply_chat_template: sandboxed, trim/lstrip blocks, raise_exception."""
    from jinja2 import TemplateError

    if any(m.images for m in messages):
        raise BackendError("This backend renders text-only chat templates, and the messages carry pictures.",
                           hint="Send pictures to a backend whose capabilities.images is set (a vision model "
                                "over HTTP, or a transformers image-text-to-text folder).")
    try:
        return _compiled(template).render(
            messages=[{"role": m.role, "content": m.content} for m in messages],
            bos_token=bos_token, eos_token=eos_token, add_generation_prompt=True)
    except TemplateError as exc:
        raise BackendError(f"The chat template could not be rendered: {exc}") from exc


def _raise_exception(message: str) -> None:
    raise BackendError(f"The chat template refused the messages: {message}")


@lru_cache(maxsize=16)
def _compiled(template: str) -> jinja2.Template:
    # A model's template compiles to the same code for every call; compiling is most of a render's time.
    from jinja2.ext import loopcontrols
    from jinja2.sandbox import ImmutableSandboxedEnvironment

    env = ImmutableSandboxedEnvironment(trim_blocks=True, lstrip_blocks=True, extensions=[loopcontrols])
    env.globals["raise_exception"] = _raise_exception
    return env.from_string(template)


def chat_format_for(entry: ModelEntry, path: Path, bos_token: str, eos_token: str,
                    override: str | None = None) -> ChatFormat:
    """The entry's template: an override, the catalog's inline text, or the GGUF's own; none is an error.

    `bos_token`/`eos_token` are the model's token texts, used when the catalog does not name them.
    """
    from nlap_local.backends.gguf_header import read_gguf_info

    bos = entry.chat_template.bos_token or bos_token
    eos = entry.chat_template.eos_token or eos_token
    if override:
        return ChatFormat(override, bos, eos, "override")
    if entry.chat_template.source == "inline" and entry.chat_template.text:
        return ChatFormat(entry.chat_template.text, bos, eos, f"catalog:{entry.id}")
    template = read_gguf_info(path).chat_template if path.suffix == ".gguf" else None
    if not template:
        # Never guess a format (llama-cpp-python would silently use "llama-2"): the prompt would be wrong.
        raise BackendError(f"Model '{entry.id}' has no chat template in {path.name}.",
                           hint=f"Name one in {entry.catalog_path} ([chat_template] source = 'inline').")
    return ChatFormat(template, bos, eos, f"gguf:{path.name}")
