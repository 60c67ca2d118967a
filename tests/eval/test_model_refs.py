"""Model references as a new user types them: a .gguf path with no catalog entry, `nlap models add`, clear errors."""

from __future__ import annotations

import json
import shutil
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.backends.catalog import ModelEntry, get_entry
from nlap_local.backends.fetch import require_cached
from nlap_local.backends.modelref import display_name, model_slug, parse_reference
from nlap_local.core.hashing import sha256_file

TINY = ("--tasks", "visual_manipulation", "--episodes", "1", "--condition", "cot", "--max-tokens", "64")


def nlap(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, timeout=900)


def closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])  # nothing listens once the probe closes


def test_spellings_parse_to_canonical_references(tmp_path: Path) -> None:
    ids = {"smollm2-135m-instruct-q4_1"}
    assert parse_reference("smollm2-135m-instruct-q4_1", ids).kind == "catalog"
    file = parse_reference(str(tmp_path / "a.gguf"), ids)
    assert (file.kind, file.text) == ("file", str(tmp_path / "a.gguf"))
    server = parse_reference("openai:http://10.0.0.2:8000/v1/#qwen2.5-7b", ids)
    assert (server.kind, server.text, server.base_url, server.model) == (
        "server", "openai:http://10.0.0.2:8000/v1#qwen2.5-7b", "http://10.0.0.2:8000/v1", "qwen2.5-7b")
    assert parse_reference("ollama/llama3.1:8b", ids).text == "openai:http://127.0.0.1:11434/v1#llama3.1:8b"
    assert parse_reference("llama-server/m", ids).text == "openai:http://127.0.0.1:8080/v1#m"
    assert parse_reference("llama-server:9001/m", ids).text == "openai:http://127.0.0.1:9001/v1#m"
    assert parse_reference("http://h:1/v1#m", ids).text == "openai:http://h:1/v1#m"
    assert display_name("openai:http://10.0.0.2:8000/v1#qwen2.5-7b") == "qwen2.5-7b"
    assert display_name("/very/long/folder/SmolLM2-135M-Instruct.Q4_1.gguf") == "SmolLM2-135M-Instruct.Q4_1"
    assert display_name("smollm2-135m-instruct-q4_1") == model_slug("smollm2-135m-instruct-q4_1") \
        == "smollm2-135m-instruct-q4_1"
    slug = model_slug("/a/my model.gguf")
    assert slug.startswith("my-model-") and slug != model_slug("/b/my model.gguf") and "/" not in slug


@pytest.mark.parametrize(("reference", "code", "message"), [
    ("{tmp}/no-such.gguf", 2, "No model file or folder at {tmp}/no-such.gguf."),
    ("openai:http://127.0.0.1:{port}/v1#qwen", 1, "Could not reach a model server at http://127.0.0.1:{port}/v1"),
    ("openai:http://127.0.0.1:{port}/v1", 2, "names no model after '#'"),
])
def test_a_reference_that_names_nothing_is_one_message_and_no_record(
        reference: str, code: int, message: str, tmp_path: Path, nlap_home: Path) -> None:
    port = closed_port()
    values = {"tmp": str(tmp_path), "port": str(port)}
    out = tmp_path / "run"
    done = nlap("eval", *TINY, "--model", reference.format(**values), "--out", str(out))
    assert done.returncode == code, done.stderr
    assert done.stderr.startswith("error: ") and message.format(**values) in done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (out / "records.jsonl").exists()


def test_a_file_that_is_not_gguf_is_refused_before_any_record(tmp_path: Path, nlap_home: Path) -> None:
    fake = tmp_path / "fake.gguf"
    fake.write_bytes(b"not a model at all")
    done = nlap("eval", *TINY, "--model", str(fake), "--out", str(tmp_path / "run"))
    assert done.returncode == 1 and f"{fake} is not a GGUF file" in done.stderr, done.stderr
    assert not (tmp_path / "run" / "records.jsonl").exists()


def tiny_gguf(path: Path, architecture: str, template: str | None) -> Path:
    """A small, well-formed GGUF v3 header (no tensors) declaring `architecture` and, if given, a chat template."""
    def text(value: str) -> bytes:
        data = value.encode()
        return struct.pack("<Q", len(data)) + data

    pairs = [("general.architecture", architecture), ("general.name", "nlap test model")]
    pairs += [("tokenizer.chat_template", template)] if template else []
    body = b"".join(text(k) + struct.pack("<I", 8) + text(v) for k, v in pairs)
    path.write_bytes(b"GGUF" + struct.pack("<IQQ", 3, 0, len(pairs)) + body + b"\0" * 4096)
    return path


def test_a_gguf_without_a_chat_template_is_refused_with_the_fix(tmp_path: Path, nlap_home: Path) -> None:
    path = tiny_gguf(tmp_path / "base.gguf", "llama", None)
    done = nlap("eval", *TINY, "--model", str(path), "--out", str(tmp_path / "run"))
    assert done.returncode == 2 and f"{path} carries no chat template" in done.stderr, done.stderr
    assert f"nlap models add {path} --chat-template" in done.stderr
    assert not (tmp_path / "run" / "records.jsonl").exists()


def test_a_gguf_llama_cpp_cannot_load_is_refused_with_its_reason(tmp_path: Path, nlap_home: Path) -> None:
    path = tiny_gguf(tmp_path / "odd.gguf", "nlapnet", "{{ messages[0].content }}")
    done = nlap("generate", "--model", str(path), "hi")
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert f"llama.cpp could not load {path} (model '{path}', GGUF architecture 'nlapnet')" in done.stderr
    assert "llama.cpp says: unknown model architecture: 'nlapnet'" in done.stderr


@pytest.fixture
def copied_gguf(default_model: ModelEntry, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The default model's file under a new name in a fresh folder, then a fresh NLAP_HOME
    (tmp_path / "nlap-home"): no catalog entry, no cached copy."""
    target = tmp_path / "my models" / "Tiny Chat.Q4_1.gguf"
    target.parent.mkdir()
    shutil.copyfile(require_cached(default_model), target)  # from the user's cache, before NLAP_HOME moves
    monkeypatch.setenv("NLAP_HOME", str(tmp_path / "nlap-home"))
    return target


@pytest.mark.slow
def test_a_gguf_path_runs_a_sweep_with_no_catalog_entry(copied_gguf: Path, default_model: ModelEntry,
                                                        tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = nlap("eval", *TINY, "--model", str(copied_gguf), "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    [record] = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    assert record["model"] == str(copied_gguf)  # the record names the file ...
    assert record["model_sha256"] == record["settings"]["model_sha256"] == default_model.sha256  # ... and its bytes
    assert record["backend"] == "llama_cpp" and record["completion_tokens"] <= 64
    assert record["transcript"].startswith(f"transcripts/{model_slug(str(copied_gguf))}/cot/")
    assert (out / record["transcript"]).is_file()
    report = (out / "report.md").read_text(encoding="utf-8")
    headers = [line for line in report.splitlines() if line.startswith("| # | task |")]
    assert headers and all("| Tiny Chat.Q4_1 cot |" in h and str(copied_gguf) not in h for h in headers)
    assert f"{copied_gguf} {default_model.sha256[:12]}" in report  # the provenance line: the file and its sha
    # the sha256 was computed once: a second run reads it from the cache (and resumes: nothing to run)
    again = nlap("eval", *TINY, "--model", str(copied_gguf), "--out", str(out), "--json", "--no-report")
    assert again.returncode == 0 and json.loads(again.stdout)["skipped"] == 1, again.stderr
    assert len(list((tmp_path / "nlap-home" / "file-hashes").glob("*.json"))) == 1


def test_models_add_writes_an_entry_that_get_entry_loads(copied_gguf: Path, default_model: ModelEntry,
                                                         tmp_path: Path) -> None:
    nlap_home = tmp_path / "nlap-home"
    done = nlap("models", "add", str(copied_gguf), "--id", "tiny-chat", "--json")
    assert done.returncode == 0, done.stderr
    added = json.loads(done.stdout)["added"]
    entry = get_entry("tiny-chat")
    assert entry.catalog_path == nlap_home / "catalog" / "tiny-chat.toml" == Path(added["catalog"])
    assert (entry.sha256, entry.size) == (sha256_file(copied_gguf), copied_gguf.stat().st_size)
    assert (entry.architecture, entry.context_length, entry.chat_template.source) == (
        default_model.architecture, default_model.context_length, "gguf")
    assert require_cached(entry).resolve() == copied_gguf  # the cache links to the file: no copy, runs at once
    again = nlap("models", "add", str(copied_gguf), "--id", "tiny-chat")
    assert again.returncode == 2 and "already exists" in again.stderr and "--force" in again.stderr
    assert nlap("models", "add", str(copied_gguf), "--id", "tiny-chat", "--force").returncode == 0
    shipped = nlap("models", "add", str(copied_gguf), "--id", default_model.id, "--force")
    assert shipped.returncode == 2 and "one of the kit's own" in shipped.stderr


def test_a_sweep_file_takes_references_and_names_itself_in_their_errors(tmp_path: Path, nlap_home: Path) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'tasks = ["rotate"]\nepisodes = 1\nmodels = ["oracle", "{tmp_path}/nope.gguf"]\n',
                     encoding="utf-8")
    done = nlap("eval", "--config", str(sweep), "--out", str(tmp_path / "run"))
    assert done.returncode == 2, done.stderr
    assert f"error: {sweep}: No model file or folder at {tmp_path}/nope.gguf." in done.stderr
    assert not (tmp_path / "run" / "records.jsonl").exists()


def test_models_pull_and_verify_take_a_gguf_path_as_make_reproduce_model_does(tmp_path: Path,
                                                                               nlap_home: Path) -> None:
    path = tiny_gguf(tmp_path / "mine.gguf", "llama", "{{ messages[0].content }}")
    pulled = nlap("models", "pull", str(path))
    assert pulled.returncode == 0, pulled.stderr
    assert pulled.stdout == f"{path}\n" and "a local model, used where it is" in pulled.stderr
    verified = nlap("models", "verify", str(path))
    assert verified.returncode == 0, verified.stderr
    assert verified.stdout == f"ok  {path}  sha256 {sha256_file(path)}\n"
    assert not (nlap_home / "models").exists()  # checked where it is: nothing copied into the cache
    path.write_bytes(path.read_bytes()[:-1] + b"\1")  # same size, other bytes, newer mtime: hashed again
    assert nlap("models", "verify", str(path)).stdout == f"ok  {path}  sha256 {sha256_file(path)}\n"
    gone = nlap("models", "pull", str(tmp_path / "gone.gguf"))
    assert gone.returncode == 2 and f"No model file or folder at {tmp_path / 'gone.gguf'}." in gone.stderr
