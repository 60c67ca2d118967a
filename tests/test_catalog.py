"""The model catalog: shipped entries parse; malformed entries fail with file, line and what is wrong."""

from __future__ import annotations

from pathlib import Path

import pytest

from nlap_local.backends.catalog import DEFAULT_MODEL, PypiSource, get_entry, load_catalog, parse_entry
from nlap_local.core.errors import ConfigError, UnknownNameError
from nlap_local.core.paths import data_dir

GOOD = """\
id = "tiny"
name = "Tiny"
backends = ["llama_cpp"]
architecture = "llama"
file = "tiny.gguf"
sha256 = "{sha}"
size = 10
context_length = 512

[[sources]]
kind = "path"
path = "/tmp/tiny.gguf"
"""
SHA = "0" * 64


def write(tmp_path: Path, text: str, name: str = "tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_every_shipped_entry_parses_and_is_consistent() -> None:
    catalog = load_catalog([data_dir("models")])
    assert set(catalog) == {
        "smollm2-135m-instruct-q4_1",
        "gemma3-270m-q4_k_m",
        "qwen2.5-coder-0.5b-instruct-q4_k_m",
        "qwen2.5-coder-1.5b-instruct-q4_k_m",
    }
    assert DEFAULT_MODEL in catalog
    for entry in catalog.values():
        assert entry.catalog_path.stem == entry.id
        assert entry.size > 1_000_000 and len(entry.sha256) == 64
        assert entry.decoding.temperature == 0.0 and entry.decoding.max_tokens == 1024
        assert isinstance(entry.sources[0], PypiSource)
    # the base Gemma GGUF has no template of its own, so its entry must name one
    gemma = catalog["gemma3-270m-q4_k_m"]
    assert gemma.chat_template.source == "inline" and "<start_of_turn>" in (gemma.chat_template.text or "")
    assert len(catalog["qwen2.5-coder-1.5b-instruct-q4_k_m"].sources[0].parts) == 22  # type: ignore[union-attr]


def test_minimal_entry_gets_defaults(tmp_path: Path) -> None:
    entry = parse_entry(write(tmp_path, GOOD.format(sha=SHA)))
    assert entry.chat_template.source == "gguf"
    assert entry.decoding.max_tokens == 1024
    assert entry.cache_path.name == "tiny.gguf"


def test_unknown_key_names_file_line_and_suggestion(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD.format(sha=SHA) + "\n[decoding]\ntemprature = 0.5\n")
    with pytest.raises(ConfigError) as err:
        parse_entry(path)
    message = str(err.value)
    assert f"{path}:15" in message
    assert "decoding.temprature" in message and "'temperature'" in message


def test_missing_field_is_named(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD.format(sha=SHA).replace('architecture = "llama"\n', ""))
    with pytest.raises(ConfigError, match="missing required field 'architecture'"):
        parse_entry(path)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (('sha256 = "' + SHA, 'sha256 = "abc'), "64 lower-case hex"),
        (("size = 10", 'size = "10"'), "must be an integer"),
        (('backends = ["llama_cpp"]', 'backends = ["llamacpp"]'), "unknown backend 'llamacpp'"),
        (('backends = ["llama_cpp"]', 'backends = ["scripted"]'), "unknown backend 'scripted'; known: llama_cpp, "
                                                                  "transformers, openai_http"),
        (('kind = "path"', 'kind = "ftp"'), "known source kinds"),
        (('id = "tiny"', 'id = "other"'), "they must agree"),
        (('file = "tiny.gguf"', 'file = "../x.gguf"'), "plain file name"),
        (("context_length = 512", "context_length = true"), "not a boolean"),
    ],
)
def test_bad_values_are_refused(tmp_path: Path, change: tuple[str, str], expected: str) -> None:
    text = GOOD.format(sha=SHA)
    assert change[0] in text
    with pytest.raises(ConfigError, match=expected):
        parse_entry(write(tmp_path, text.replace(*change)))


def test_toml_syntax_error_names_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD.format(sha=SHA) + "\nbroken = [\n")
    with pytest.raises(ConfigError, match=r"tiny\.toml: invalid TOML"):
        parse_entry(path)


def test_pypi_part_must_pin_a_version(tmp_path: Path) -> None:
    text = GOOD.format(sha=SHA).replace(
        'kind = "path"\npath = "/tmp/tiny.gguf"\n', 'kind = "pypi"\nparts = [{ package = "x", member = "a" }]\n'
    )
    with pytest.raises(ConfigError, match="must pin one version"):
        parse_entry(write(tmp_path, text))


def test_duplicate_ids_across_folders_fail(tmp_path: Path) -> None:
    one, two = tmp_path / "a", tmp_path / "b"
    one.mkdir()
    two.mkdir()
    write(one, GOOD.format(sha=SHA))
    write(two, GOOD.format(sha=SHA))
    with pytest.raises(ConfigError, match="defined twice"):
        load_catalog([one, two])


def test_unknown_model_suggests_closest() -> None:
    with pytest.raises(UnknownNameError) as err:
        get_entry("smolm2")
    assert "Did you mean 'smollm2-135m-instruct-q4_1'" in str(err.value)
    with pytest.raises(UnknownNameError) as err:
        get_entry("qwen2.5-coder-0.5b")
    assert "Did you mean 'qwen2.5-coder-0.5b-instruct-q4_k_m'" in str(err.value)


def test_user_catalog_folder_adds_models(nlap_home: Path) -> None:
    user = nlap_home / "catalog"
    user.mkdir(parents=True)
    write(user, GOOD.format(sha=SHA))
    assert "tiny" in load_catalog()
