"""Model references: a catalog id, a GGUF file, a Hugging Face folder or a server model, resolved to a ModelEntry."""

from __future__ import annotations

import json
import os
import re
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nlap_local.backends.catalog import ID, ChatTemplate, Decoding, ModelEntry, PathSource, load_catalog
from nlap_local.backends.errors import ModelReferenceError, ModelServerUnreachable
from nlap_local.core.hashing import sha256_text

SERVER_PREFIX = "openai:"
# shorthand -> (default port, the dialect its server takes when /v1/models does not say which server it is)
SHORTHANDS = {
    "ollama": (11434, "json_schema"),  # Ollama
    "llama-server": (8080, "gbnf"),  # llama.cpp's C++ server
    "vllm": (8000, "json_schema"),  # vLLM
    "lmstudio": (1234, "json_schema"),  # LM Studio
}
# a /v1/models entry's owned_by -> the constraint dialect that server takes (docs/backends.md, dialects)
OWNED_BY_DIALECT = {"me": "gbnf", "llamacpp": "gbnf", "vllm": "json_schema", "library": "json_schema"}
SHORTHAND = re.compile(r"^(?P<kind>[a-z-]+)(?::(?P<port>\d{1,5}))?/(?P<name>.+)$")
SPELLINGS = ("a catalog id; a .gguf file (PATH); a Hugging Face folder (PATH); a server model "
             "openai:http://HOST:PORT/v1#NAME, or ollama[:PORT]/NAME, llama-server[:PORT]/NAME, vllm[:PORT]/NAME, "
             "lmstudio[:PORT]/NAME")
PROBE_TIMEOUT_S = 10.0
CHAT_TEMPLATE_FILES = ("chat_template.jinja", "chat_template.json")


@dataclass(frozen=True)
class Reference:
    """A parsed model name, before anything is read: its kind and the canonical string that names it."""

    kind: str  # "catalog" | "file" (a .gguf file or a Hugging Face folder) | "server"
    text: str  # canonical: the catalog id, the absolute path, or openai:BASE_URL#NAME
    path: Path | None = None
    base_url: str = ""
    model: str = ""
    server_kind: str = ""  # the shorthand used, if any (a dialect default)


def parse_reference(text: str, catalog_ids: Any = None) -> Reference:
    """The reference `text` spells (no file or server is read); a catalog id wins over a same-named file."""
    text = text.strip()
    if text.startswith(SERVER_PREFIX) or text.startswith(("http://", "https://")):
        return _server(text.removeprefix(SERVER_PREFIX), "")
    match = SHORTHAND.match(text)
    if match and match["kind"] in SHORTHANDS:
        port = int(match["port"]) if match["port"] else SHORTHANDS[match["kind"]][0]
        return _server(f"http://127.0.0.1:{port}/v1#{match['name']}", match["kind"])
    ids = catalog_ids if catalog_ids is not None else load_catalog()
    if text in ids:
        return Reference("catalog", text)
    if looks_like_path(text):
        path = Path(text).expanduser().absolute()
        return Reference("file", str(path), path=path)
    return Reference("catalog", text)  # an unknown id: get_entry's error suggests the closest


def looks_like_path(text: str) -> bool:
    """A name that can only be meant as a file or folder (never a catalog id)."""
    return "/" in text or os.sep in text or text.startswith(("~", ".")) or text.endswith(".gguf")


def _server(spec: str, server_kind: str) -> Reference:
    base_url, sep, model = spec.partition("#")
    base_url = base_url.rstrip("/")
    if not base_url.startswith(("http://", "https://")):
        raise ModelReferenceError(f"The server model {spec!r} has no http:// or https:// URL.",
                                  hint="Write it as openai:http://HOST:PORT/v1#MODEL.")
    if not sep or not model:
        raise ModelReferenceError(f"The server model {spec!r} names no model after '#'.",
                                  hint=f"Write it as openai:{base_url}#MODEL; {base_url}/models lists the names.")
    return Reference("server", f"{SERVER_PREFIX}{base_url}#{model}", base_url=base_url, model=model,
                     server_kind=server_kind)


def display_name(model: str) -> str:
    """A short name for reports: a catalog id or baseline as it is, a file's name without .gguf, a server
    model's name (read from the string alone)."""
    if model.startswith(SERVER_PREFIX):
        return model.rpartition("#")[2]
    if looks_like_path(model):
        name = Path(model.rstrip("/")).name
        return name.removesuffix(".gguf") or model
    return model


def model_slug(model: str) -> str:
    """A file-system-safe, short name for a model's folders: a catalog id as it is, else its display name
    and a hash of the whole reference (two files of one name stay apart)."""
    if ID.match(model) and "/" not in model:
        return model
    short = re.sub(r"[^A-Za-z0-9._-]+", "-", display_name(model)).strip("-.")[:48] or "model"
    return f"{short}-{sha256_text(model)[:8]}"


_RESOLVED: dict[tuple[Any, ...], ModelEntry] = {}


def resolve_model(text: str) -> ModelEntry:
    """The entry `text` names: a catalog entry, or one made for a file, folder or server model (its sha256
    computed once per file version, its header or the server asked). Every failure names the fix."""
    from nlap_local.backends.catalog import get_entry

    catalog = load_catalog()
    ref = parse_reference(text, catalog)
    if ref.kind == "catalog":
        return catalog[ref.text] if ref.text in catalog else get_entry(ref.text)
    key: tuple[Any, ...] = (ref.text, *_version(ref))
    if key not in _RESOLVED:
        _RESOLVED[key] = _server_entry(ref) if ref.kind == "server" else _file_entry(ref)
    return _RESOLVED[key]


def canonical_model(text: str) -> str:
    """The canonical name of a catalog id or reference, after checking that it resolves."""
    return resolve_model(text).ref


def _version(ref: Reference) -> tuple[Any, ...]:
    if ref.path is None:
        return (os.environ.get("NLAP_OPENAI_DIALECT"),)
    try:
        stat = ref.path.stat()
    except OSError:
        return ()
    return (stat.st_size, stat.st_mtime_ns)


def _file_entry(ref: Reference) -> ModelEntry:
    assert ref.path is not None
    path = ref.path
    if path.is_dir():
        return _folder_entry(ref, path)
    if not path.is_file():
        where = path.parent if path.parent.is_dir() else None
        near = sorted(p.name for p in where.glob("*.gguf"))[:5] if where else []
        raise ModelReferenceError(
            f"No model file or folder at {path}.",
            hint=(f"{where} holds: {', '.join(near)}." if near else "Check the path.")
            + f" A model is named by {SPELLINGS}.")
    if path.suffix != ".gguf":
        raise ModelReferenceError(f"{path} is not a .gguf file.",
                                  hint="Name a GGUF file (ending in .gguf) or a Hugging Face model folder.")
    from nlap_local.backends.gguf_header import read_gguf_info

    info = read_gguf_info(path)  # not GGUF, or cut short: ModelFileError with the reason
    if not info.chat_template:
        raise ModelReferenceError(
            f"{path} carries no chat template in its GGUF header, so the kit cannot write its prompts.",
            hint=f"Give it an id with a template: nlap models add {path} --chat-template TEMPLATE.jinja")
    sha, size = file_sha256(path)
    return ModelEntry(
        id=entry_id(path.stem), name=info.name or path.stem, description=f"the GGUF file {path}",
        backends=("llama_cpp", "transformers"), architecture=info.architecture, file=path.name, sha256=sha, size=size,
        context_length=info.context_length or 4096, license="unknown", chat_template=ChatTemplate("gguf"),
        decoding=Decoding(), sources=(PathSource(path),), catalog_path=path, reference=ref.text, local_path=path)


def file_sha256(path: Path) -> tuple[str, int]:
    """`path`'s sha256 and size: hashed once per size and mtime, then read from the kit's cache."""
    from nlap_local.backends.fetch import known_sha256, remember_sha256
    from nlap_local.core.hashing import sha256_file
    from nlap_local.core.progress import note

    stat = path.stat()
    sha = known_sha256(path)
    if sha is None:
        if stat.st_size > 256 << 20:
            note(f"hashing {path} ({stat.st_size / 1e9:.1f} GB), once")
        sha = sha256_file(path)
        remember_sha256(path, sha, stat)
    return sha, stat.st_size


def _folder_entry(ref: Reference, folder: Path) -> ModelEntry:
    config = _json(folder / "config.json")
    if config is None:
        raise ModelReferenceError(f"{folder} is a folder without a config.json, so it is no Hugging Face model.",
                                  hint="Name a model folder (config.json, safetensors, tokenizer) or a .gguf file.")
    tokenizer = _json(folder / "tokenizer_config.json") or {}
    # a vision model's processor may keep its template in chat_template.json
    if not tokenizer.get("chat_template") and not any((folder / f).is_file() for f in CHAT_TEMPLATE_FILES):
        raise ModelReferenceError(f"{folder} has no chat template (tokenizer_config.json, chat_template.jinja or "
                                  "chat_template.json).",
                                  hint="Add one to the folder; the kit writes its prompts with it.")
    digest, size = [], 0
    for file in sorted(p for p in folder.rglob("*") if p.is_file() and not p.name.startswith(".")):
        sha, length = file_sha256(file)
        digest.append(f"{file.relative_to(folder)}\0{sha}\n")
        size += length
    context = config.get("max_position_embeddings")
    return ModelEntry(
        id=entry_id(folder.name), name=folder.name, description=f"the Hugging Face folder {folder}",
        backends=("transformers",), architecture=str(config.get("model_type", "unknown")), file=folder.name,
        sha256=sha256_text("".join(digest)), size=size,
        context_length=context if isinstance(context, int) and context > 0 else 4096, license="unknown",
        chat_template=ChatTemplate("gguf"), decoding=Decoding(), sources=(PathSource(folder),), catalog_path=folder,
        reference=ref.text, format="hf_folder", local_path=folder)


def _json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def entry_id(name: str) -> str:
    """A catalog-style id made from a file or model name (lower case, unsafe characters as '-')."""
    return re.sub(r"[^a-z0-9._-]+", "-", name.lower()).strip("-.") or "model"


def api_key() -> str | None:
    """The server's API key, from the environment only (NLAP_OPENAI_API_KEY, else OPENAI_API_KEY)."""
    return os.environ.get("NLAP_OPENAI_API_KEY") or os.environ.get("OPENAI_API_KEY")


def served_models(base_url: str) -> list[dict[str, Any]]:
    """What the server at `base_url` lists at /models; one that does not answer raises ModelServerUnreachable."""
    url = base_url.rstrip("/") + "/models"
    headers = {"Accept": "application/json"}
    if key := api_key():
        headers["Authorization"] = f"Bearer {key}"
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=PROBE_TIMEOUT_S) as response:
            data = json.loads(response.read(4 << 20))
    except urllib.error.HTTPError as exc:
        hint = ("Check the API key (NLAP_OPENAI_API_KEY or OPENAI_API_KEY)." if exc.code in (401, 403)
                else "Check the URL: it is the server's OpenAI base, usually ending in /v1.")
        raise ModelServerUnreachable(f"The model server at {base_url} answered HTTP {exc.code} to GET {url}.",
                                     hint=hint) from exc
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise ModelServerUnreachable(f"Could not reach a model server at {base_url} ({reason}).",
                                     hint="Start the server, or check the host and port in the reference.") from exc
    except ValueError as exc:
        raise ModelServerUnreachable(f"The server at {base_url} answered GET {url} with something that is not JSON.",
                                     hint="Check the URL: it is the server's OpenAI base, usually ending in /v1.") from exc
    items = data.get("data") if isinstance(data, dict) else None
    if not isinstance(items, list):
        raise ModelServerUnreachable(f"The server at {base_url} sent no model list at {url}.",
                                     hint="Check the URL: it is the server's OpenAI base, usually ending in /v1.")
    return [m for m in items if isinstance(m, dict) and isinstance(m.get("id"), str)]


def _server_entry(ref: Reference) -> ModelEntry:
    served = served_models(ref.base_url)
    names = [m["id"] for m in served]
    found = next((m for m in served if m["id"] in (ref.model, f"{ref.model}:latest")), None)
    if found is None:
        from nlap_local.core.registry import closest

        near = closest(ref.model, names)
        raise ModelReferenceError(
            f"The server at {ref.base_url} does not serve a model named '{ref.model}'; it serves: "
            f"{', '.join(names) or 'nothing'}.",
            hint=(f"Did you mean openai:{ref.base_url}#{near[0]}?" if near else
                  f"Name one of them after '#': openai:{ref.base_url}#NAME."))
    dialect = os.environ.get("NLAP_OPENAI_DIALECT") or server_dialect(found, ref.server_kind)
    from nlap_local.backends.http_dialects import check_dialect

    check_dialect(dialect)
    reported = {k: v for k, v in found.items() if k != "created"}  # vLLM stamps the time of the request
    meta: dict[str, Any] = found["meta"] if isinstance(found.get("meta"), dict) else {}
    context = meta.get("n_ctx_train")
    return ModelEntry(
        id=entry_id(ref.model), name=ref.model, description=f"{ref.model} on the server at {ref.base_url}",
        backends=("openai_http",), architecture="", file="", sha256="", size=int(meta.get("size") or 0),
        context_length=context if isinstance(context, int) and context > 0 else 4096, license="unknown",
        chat_template=ChatTemplate("gguf"), decoding=Decoding(), sources=(), reference=ref.text, format="server",
        origin={"base_url": ref.base_url, "model": ref.model, "dialect": dialect, "served": reported})


def server_dialect(served: dict[str, Any], server_kind: str = "") -> str:
    """The constraint dialect for a served model: from the server's own word (owned_by), else the shorthand's."""
    owner = served.get("owned_by")
    if isinstance(owner, str) and owner in OWNED_BY_DIALECT:
        return OWNED_BY_DIALECT[owner]
    return SHORTHANDS[server_kind][1] if server_kind in SHORTHANDS else "json_schema"


def http_config(entry: ModelEntry) -> Any:
    """The HttpConfig for a server model's entry (the key and timeout from the environment)."""
    from nlap_local.backends.openai_http import HttpConfig

    assert entry.origin is not None
    return HttpConfig.from_env(entry.origin["model"], base_url=entry.origin["base_url"],
                               dialect=entry.origin["dialect"], api_key=api_key())
