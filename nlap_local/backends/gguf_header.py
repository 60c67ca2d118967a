"""Reads the metadata of a GGUF file (architecture, context length, chat template) without loading tensors."""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from nlap_local.core.errors import ModelFileError

MAGIC = b"GGUF"
_SCALARS = {0: "<B", 1: "<b", 2: "<H", 3: "<h", 4: "<I", 5: "<i", 6: "<f", 7: "<?", 10: "<Q", 11: "<q", 12: "<d"}
STRING, ARRAY = 8, 9
MAX_STRING = 64 << 20  # a chat template or token is far smaller; more means a corrupt file


@dataclass(frozen=True)
class GgufInfo:
    """What the kit needs from a GGUF header."""

    version: int
    architecture: str
    context_length: int | None
    chat_template: str | None
    name: str | None
    tensor_count: int
    metadata_keys: tuple[str, ...]


def read_gguf_info(path: Path) -> GgufInfo:
    """Parse the header of `path`; a file that is not GGUF or is cut short raises ModelFileError. A file
    already read, unchanged since (same size and modification time), is not parsed again: a model load reads
    the header several times, and walking a 49k-token vocabulary in Python takes about 0.4 s each."""
    stat = path.stat()
    return _read(path.resolve(), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=32)
def _read(path: Path, size: int, mtime_ns: int) -> GgufInfo:
    try:
        with path.open("rb") as handle:
            return _parse(handle, path)
    except (struct.error, EOFError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path} is not a readable GGUF file (its header is truncated or corrupt: {exc}).") from exc


def _parse(handle: IO[bytes], path: Path) -> GgufInfo:
    if handle.read(4) != MAGIC:
        raise ModelFileError(f"{path} is not a GGUF file (it does not start with the bytes 'GGUF').")
    (version,) = _unpack(handle, "<I")
    if version < 2:
        raise ModelFileError(f"{path} is GGUF version {version}; only versions 2 and later are supported.")
    tensor_count, kv_count = _unpack(handle, "<QQ")
    wanted: dict[str, Any] = {}
    keys = []
    for _ in range(kv_count):
        key = _string(handle)
        keys.append(key)
        (kind,) = _unpack(handle, "<I")
        interesting = key == "general.architecture" or key == "general.name" or key == "tokenizer.chat_template" \
            or key.endswith(".context_length")
        value = _value(handle, kind, keep=interesting)
        if interesting:
            wanted[key] = value
    arch = wanted.get("general.architecture")
    if not isinstance(arch, str):
        raise ModelFileError(f"{path} has no 'general.architecture' in its GGUF metadata.")
    context = wanted.get(f"{arch}.context_length")
    return GgufInfo(version, arch, int(context) if context is not None else None,
                    wanted.get("tokenizer.chat_template"), wanted.get("general.name"), tensor_count, tuple(keys))


def _unpack(handle: IO[bytes], fmt: str) -> tuple[Any, ...]:
    size = struct.calcsize(fmt)
    data = handle.read(size)
    if len(data) != size:
        raise EOFError("unexpected end of file")
    return struct.unpack(fmt, data)


def _string(handle: IO[bytes], keep: bool = True) -> str:
    (length,) = _unpack(handle, "<Q")
    if length > MAX_STRING:
        raise EOFError(f"string of {length} bytes")
    if not keep:
        handle.seek(length, 1)
        return ""
    data = handle.read(length)
    if len(data) != length:
        raise EOFError("unexpected end of file")
    return data.decode("utf-8")


def _value(handle: IO[bytes], kind: int, keep: bool) -> Any:
    if kind in _SCALARS:
        return _unpack(handle, _SCALARS[kind])[0]
    if kind == STRING:
        return _string(handle, keep)
    if kind == ARRAY:
        item_kind, count = _unpack(handle, "<IQ")
        if item_kind in _SCALARS and not keep:
            handle.seek(struct.calcsize(_SCALARS[item_kind]) * count, 1)
            return None
        items = [_value(handle, item_kind, keep) for _ in range(count)]
        return items if keep else None
    raise struct.error(f"unknown GGUF value type {kind}")
