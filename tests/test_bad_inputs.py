"""A user's mistakes through the real `nlap` command: each is one clear paragraph and an exit code, never a traceback."""

from __future__ import annotations

import hashlib
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

MODEL = "smollm2-135m-instruct-q4_1"


def nlap(*args: str, home: Path | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NLAP_DEBUG": ""}
    if home is not None:
        env["NLAP_HOME"] = str(home)
    return subprocess.run([sys.executable, "-m", "nlap_local", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=180, check=False)


def one_paragraph(done: subprocess.CompletedProcess[str], code: int) -> str:
    """The error message, after checking the exit code and that it is the only error output."""
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, done.stderr
    return errors[0]


@pytest.mark.parametrize("args, suggestion", [
    (["eval", "--tasks", "rotat", "--model", "oracle"], "'rotate'"),
    (["eval", "--tasks", "rotate", "--model", "smolm2"], f"'{MODEL}'"),
    (["eval", "--tasks", "rotate", "--model", MODEL, "--condition", "cto"], "'cot'"),
    (["eval", "--tasks", "rotate", "--model", "oracle", "--describer", "ground_truht"], "'ground_truth'"),
    (["episode", "--task", "rotat", "--seed", "0"], "'rotate'"),
    (["episode", "--task", "rotate", "--seed", "0", "--model", "smolm2"], f"'{MODEL}'"),
    (["episode", "--task", "rotate", "--seed", "0", "--condition", "cott"], "'cot'"),
    (["describe", "--task", "rotate", "--seed", "0", "--describer", "nosy"], "'noisy'"),
])
def test_unknown_names_suggest_the_closest(tmp_path: Path, args: list[str], suggestion: str) -> None:
    extra = ["--out", str(tmp_path / "run")] if args[0] == "eval" else []
    message = one_paragraph(nlap(*args, *extra), 2)
    assert "Unknown" in message and f"Did you mean {suggestion}" in message
    assert not (tmp_path / "run" / "records.jsonl").exists()


@pytest.mark.parametrize("text, expected", [
    ('tasks = ["rotate"\nmodels = ["oracle"]\n', "sweep.toml:2: invalid TOML: Unclosed array"),
    ('tasks = ["rotate"]\nepisodez = 3\n', "sweep.toml:2: 'episodez' is not a known key (did you mean 'episodes'?)"),
    ('tasks = ["rotate"]\nepisodes = "three"\n', "sweep.toml:2: 'episodes' must be an integer, not str 'three'"),
    ('tasks = ["rotate"]\nmodels = ["oracle"]\nworkers = 0\n', "sweep.toml:3: 'workers' must be at least 1, not 0"),
    ('tasks = [\n  "rotate",\n  "rotat",\n]\nmodels = ["oracle"]\n', "sweep.toml:3: Unknown task 'rotat'"),
    ('tasks = ["rotate"]\nmodels = ["oracle", "orcle"]\n', "sweep.toml:2: Unknown model 'orcle'"),
    ('tasks = ["rotate"]\n\nconditions = ["cott"]\n', "sweep.toml:3: Unknown prompt condition 'cott'"),
])
def test_a_malformed_sweep_file_names_file_line_and_what(tmp_path: Path, text: str, expected: str) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(text, encoding="utf-8")
    message = one_paragraph(nlap("eval", "--config", str(sweep), "--out", str(tmp_path / "run")), 2)
    assert f"{tmp_path}/{expected}" in message


def gguf(architecture: str) -> bytes:
    """A small, well-formed GGUF v3 header (no tensors) declaring `architecture`."""
    def text(value: str) -> bytes:
        data = value.encode()
        return struct.pack("<Q", len(data)) + data

    pairs = [("general.architecture", architecture), ("general.name", "nlap test model")]
    body = b"".join(text(k) + struct.pack("<I", 8) + text(v) for k, v in pairs)
    return b"GGUF" + struct.pack("<IQQ", 3, 0, len(pairs)) + body + b"\0" * 4096


def catalog_model(home: Path, tmp_path: Path, data: bytes, architecture: str, model_id: str = "tiny-test") -> Path:
    """A user catalog entry for `data` (a path source beside it) in NLAP_HOME, pulled into the cache."""
    original = tmp_path / f"{model_id}.gguf"
    original.write_bytes(data)
    (home / "catalog").mkdir(parents=True, exist_ok=True)
    (home / "catalog" / f"{model_id}.toml").write_text(
        f'id = "{model_id}"\nname = "tiny"\nbackends = ["llama_cpp"]\narchitecture = "{architecture}"\n'
        f'file = "{model_id}.gguf"\nsha256 = "{hashlib.sha256(data).hexdigest()}"\nsize = {len(data)}\n'
        f'context_length = 512\n\n[[sources]]\nkind = "path"\npath = "{original}"\n', encoding="utf-8")
    pulled = nlap("models", "pull", model_id, "-q", home=home)
    assert pulled.returncode == 0, pulled.stderr
    return home / "models" / model_id / f"{model_id}.gguf"


def damage(path: Path, how: str, home: Path) -> str:
    """Damage a cached model file (or its entry) the way a user's disk or edit would; returns the expected words."""
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
        return f"expected {len(data):,} bytes, found {len(data) // 2:,} bytes; the file is truncated"
    if how == "corrupt":
        flipped = bytearray(data)
        flipped[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(flipped))
        return "the file is corrupt"
    entry = home / "catalog" / "tiny-test.toml"  # "wrong checksum": the entry now names another file
    text = entry.read_text(encoding="utf-8")
    entry.write_text(text.replace(hashlib.sha256(data).hexdigest(), "0" * 64), encoding="utf-8")
    return f"expected sha256 {'0' * 64}, found sha256 {hashlib.sha256(data).hexdigest()}"


@pytest.mark.parametrize("how", ["truncated", "corrupt", "wrong checksum"])
def test_a_bad_model_file_is_refused_before_loading_with_the_repull_command(tmp_path: Path, how: str) -> None:
    home = tmp_path / "home"
    path = catalog_model(home, tmp_path, gguf("llama"), "llama")
    expected = damage(path, how, home)
    message = one_paragraph(nlap("generate", "--model", "tiny-test", "hi", home=home), 1)
    assert expected in message and "It was not loaded" in message and str(path) in message
    assert "nlap models pull tiny-test --force" in message and "llama.cpp" not in message
    # a sweep refuses it before its first episode, baselines included
    run = tmp_path / "run"
    swept = nlap("eval", "--tasks", "rotate", "--episodes", "1", "--model", "oracle", "--model", "tiny-test",
                 "--out", str(run), home=home)
    assert expected in one_paragraph(swept, 1) and not (run / "records.jsonl").exists()
    if how != "wrong checksum":  # the command the message gives repairs the file
        assert nlap("models", "pull", "tiny-test", "--force", "-q", home=home).returncode == 0
        assert nlap("models", "verify", "tiny-test", "-q", home=home).returncode == 0


def test_an_architecture_llama_cpp_cannot_load_is_named_with_the_file(tmp_path: Path) -> None:
    home = tmp_path / "home"
    path = catalog_model(home, tmp_path, gguf("nlapnet"), "nlapnet")
    message = one_paragraph(nlap("generate", "--model", "tiny-test", "hi", home=home), 1)
    assert f"llama.cpp could not load {path}" in message and "GGUF architecture 'nlapnet'" in message
    assert "llama.cpp says: unknown model architecture: 'nlapnet'" in message
    assert "cannot run 'nlapnet' models" in message


def test_a_file_whose_architecture_differs_from_its_entry_is_refused(tmp_path: Path) -> None:
    home = tmp_path / "home"
    path = catalog_model(home, tmp_path, gguf("nlapnet"), "llama")
    message = one_paragraph(nlap("generate", "--model", "tiny-test", "hi", home=home), 2)
    assert f"{path} is a 'nlapnet' GGUF" in message and "says architecture = 'llama'" in message


def unwritable_homes(tmp_path: Path) -> list[tuple[str, Path]]:
    """Cache roots nobody can write: a file where the folder should be (holds even for root), and a
    read-only folder (only when not root: root writes through permissions)."""
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file, not a folder")
    homes = [("file in place", blocker)]
    if os.geteuid() != 0:
        readonly = tmp_path / "read-only"
        readonly.mkdir()
        readonly.chmod(0o500)
        homes.append(("read-only", readonly))
    return homes


def test_a_cache_folder_that_cannot_be_written_says_so_and_how_to_move_it(tmp_path: Path) -> None:
    for label, home in unwritable_homes(tmp_path):
        run = tmp_path / f"run-{label}"
        swept = nlap("eval", "--tasks", "rotate", "--episodes", "1", "--model", "oracle", "--out", str(run),
                     "--no-report", home=home)
        message = one_paragraph(swept, 1)
        assert f"into the cache folder {home} (NLAP_HOME)" in message, label
        assert "Set NLAP_HOME to a folder you can write to" in message
        assert run.is_dir() and not (run / "records.jsonl").exists()
        pulled = one_paragraph(nlap("models", "pull", MODEL, home=home), 1)
        assert f"Cannot write model '{MODEL}' into the cache folder {home}" in pulled, label


def test_a_run_folder_that_cannot_be_written_is_a_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    message = one_paragraph(nlap("eval", "--tasks", "rotate", "--model", "oracle", "--out", str(blocker / "run")), 1)
    assert f"Cannot write the run folder {blocker / 'run'}" in message and "--out" in message
