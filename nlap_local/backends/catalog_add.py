"""Writes a catalog entry for a local GGUF file into the user's catalog folder (`nlap models add`)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from nlap_local.backends.catalog import ID, ModelEntry, catalog_dirs, load_catalog, parse_entry
from nlap_local.backends.errors import ModelReferenceError
from nlap_local.core.errors import ConfigError
from nlap_local.core.paths import cache_writes


def add_model(path: Path, model_id: str | None = None, *, force: bool = False,
              chat_template: str | None = None) -> ModelEntry:
    """Hash and inspect `path`, write `$NLAP_HOME/catalog/<id>.toml` for it and link the file into the cache
    (no copy), so `id` runs at once; an id that exists is refused unless `force` (a shipped one always)."""
    from nlap_local.backends.gguf_header import read_gguf_info
    from nlap_local.backends.modelref import entry_id, file_sha256

    path = path.expanduser().absolute()
    if not path.is_file():
        raise ModelReferenceError(f"No file at {path}.", hint="Name a GGUF file: nlap models add PATH [--id ID].")
    info = read_gguf_info(path)
    if not info.chat_template and not chat_template:
        raise ModelReferenceError(f"{path} carries no chat template in its GGUF header.",
                                  hint="Give one: nlap models add PATH --chat-template TEMPLATE.jinja")
    model_id = model_id or entry_id(path.stem)
    if not ID.match(model_id):
        raise ConfigError(f"The id {model_id!r} must be lower-case letters, digits, '.', '_' or '-'.",
                          hint="Choose one with --id.")
    user = catalog_dirs()[-1]
    target = user / f"{model_id}.toml"
    existing = load_catalog().get(model_id)
    if existing is not None and existing.catalog_path.parent != user:
        raise ConfigError(f"Model id '{model_id}' is one of the kit's own ({existing.catalog_path}).",
                          hint="Choose another with --id.")
    if existing is not None and not force:
        raise ConfigError(f"Model id '{model_id}' already exists: {existing.catalog_path}.",
                          hint="Choose another with --id, or replace it with --force.")
    sha, size = file_sha256(path)
    template = ('[chat_template]\nsource = "inline"\ntext = ' + json.dumps(chat_template) + "\n") if chat_template \
        else '[chat_template]\nsource = "gguf"\n'
    text = (f"# written by `nlap models add` for {path}\n"
            f"id = {json.dumps(model_id)}\n"
            f"name = {json.dumps(info.name or path.stem)}\n"
            f"description = {json.dumps('the local file ' + str(path))}\n"
            'backends = ["llama_cpp", "transformers"]\n'
            f"architecture = {json.dumps(info.architecture)}\n"
            f"file = {json.dumps(path.name)}\n"
            f'sha256 = "{sha}"\n'
            f"size = {size}\n"
            f"context_length = {info.context_length or 4096}\n"
            'license = "unknown"\n\n'
            f"{template}\n"
            "[[sources]]\n"
            'kind = "path"\n'
            f"path = {json.dumps(str(path))}\n")
    with cache_writes("the user's model catalog"):
        user.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(f".{target.name}.partial-{os.getpid()}")
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, target)
    entry = parse_entry(target)
    _link_into_cache(entry, path)
    return entry


def _link_into_cache(entry: ModelEntry, path: Path) -> None:
    """The cache holds a link to the user's file, not a copy; a later pull copies it only if the link breaks."""
    from nlap_local.backends.fetch import mark_verified

    link = entry.cache_path
    with cache_writes(f"model '{entry.id}'"):
        link.parent.mkdir(parents=True, exist_ok=True)
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(path)
        mark_verified(entry)
