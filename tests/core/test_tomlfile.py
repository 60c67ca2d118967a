"""Strict TOML loading: syntax errors, unknown keys, missing fields and wrong types name the file and line."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from nlap_local.core.errors import ConfigError
from nlap_local.core.tomlfile import TableReader, line_of, line_of_value, load_toml

SWEEP = textwrap.dedent("""\
    # a sweep
    name = "demo"
    episodes = 3
    transcripts = true
    'quoted' = 1

    [decoding]
    temperature = 0.5
    max_tokens = 64

    [[sources]]
    kind = "path"
""")


def reader(tmp_path: Path, text: str = SWEEP) -> TableReader:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    data, loaded = load_toml(path)
    return TableReader(path, loaded, data)


def test_load_returns_the_data_and_the_text(tmp_path: Path) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    data, text = load_toml(path)
    assert text == SWEEP
    assert data["decoding"] == {"temperature": 0.5, "max_tokens": 64} and data["sources"] == [{"kind": "path"}]


def test_a_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nepisodes = 3\ntasks = [1,, 2]\nfirst_seed = 0\n')
    with pytest.raises(ConfigError) as err:
        load_toml(path)
    assert str(err.value).startswith(f"{path}:3: invalid TOML: ") and err.value.exit_code == 2
    path.write_text('name = "x"\nname = "y"\n')
    with pytest.raises(ConfigError, match=rf"^{path}:2: invalid TOML: "):
        load_toml(path)


def test_a_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=rf"^Cannot read {tmp_path / 'absent.toml'}: No such file or directory\.$"):
        load_toml(tmp_path / "absent.toml")


def test_a_file_that_is_not_utf8_says_where(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "café"\n'.encode("latin-1"))
    with pytest.raises(ConfigError, match=rf"^{path} is not UTF-8 text \(invalid continuation byte at byte 11\)\.$"):
        load_toml(path)


@pytest.mark.parametrize("key, line", [("name", 2), ("episodes", 3), ("quoted", 5), ("decoding", 7),
                                       ("max_tokens", 9), ("sources", 11), ("absent", None)])
def test_line_of_finds_assignments_and_table_headers(key: str, line: int | None) -> None:
    assert line_of(SWEEP, key) == line


def test_line_of_matches_whole_keys_and_dotted_ones() -> None:
    text = 'episodes_max = 1\nepisodes.first = 2\nx = "episodes = 3"\n'
    assert line_of(text, "episodes") == 2
    assert line_of(text, "x") == 3


def test_line_of_value_finds_a_quoted_value() -> None:
    assert line_of_value(SWEEP, "demo") == 2
    assert line_of_value("tasks = ['rotat']\n", "rotat") == 1
    assert line_of_value(SWEEP, "absent") is None


def test_an_unknown_key_names_line_and_the_closest_key(tmp_path: Path) -> None:
    table = reader(tmp_path, 'name = "x"\nepisdoes = 3\n')
    with pytest.raises(ConfigError) as err:
        table.check_keys(["name", "episodes", "tasks"])
    assert str(err.value) == (f"{table.path}:2: 'episdoes' is not a known key (did you mean 'episodes'?); "
                              "known keys: name, episodes, tasks.")


def test_an_unknown_key_with_nothing_close_lists_the_known_ones(tmp_path: Path) -> None:
    table = reader(tmp_path, "zzzzzz = 3\n")
    with pytest.raises(ConfigError) as err:
        table.check_keys(["name", "episodes"])
    assert str(err.value) == f"{table.path}:1: 'zzzzzz' is not a known key; known keys: name, episodes."


def test_an_unknown_key_in_a_sub_table_is_named_with_its_table(tmp_path: Path) -> None:
    table = reader(tmp_path, "[decoding]\ntemprature = 0.5\n")
    sub = table.sub("decoding", table.data["decoding"])
    with pytest.raises(ConfigError) as err:
        sub.check_keys(["temperature", "top_p"])
    assert str(err.value).startswith(f"{table.path}:2: 'decoding.temprature' is not a known key "
                                     "(did you mean 'temperature'?)")


def test_get_returns_values_and_defaults(tmp_path: Path) -> None:
    table = reader(tmp_path)
    assert table.get("name", str) == "demo"
    assert table.get("episodes", int) == 3
    assert table.get("transcripts", bool) is True
    assert table.get("first_seed", int, 0) == 0
    assert table.get("decoding", dict) == {"temperature": 0.5, "max_tokens": 64}


def test_a_missing_field_is_named(tmp_path: Path) -> None:
    table = reader(tmp_path)
    with pytest.raises(ConfigError, match=rf"^{table.path}: missing required field 'sha256'\.$"):
        table.get("sha256", str)
    with pytest.raises(ConfigError, match="missing required field 'size'"):
        table.get("size", int, 10, required=True)
    sub = table.sub("decoding", table.data["decoding"])
    with pytest.raises(ConfigError, match=r"missing required field 'decoding\.seed'"):
        sub.get("seed", int)


def test_a_boolean_where_a_number_is_expected_is_refused(tmp_path: Path) -> None:
    table = reader(tmp_path)
    with pytest.raises(ConfigError) as err:
        table.get("transcripts", int)
    assert str(err.value) == f"{table.path}:4: 'transcripts' must be an integer, not a boolean."
    with pytest.raises(ConfigError, match="'transcripts' must be an integer or a number, not a boolean"):
        table.get("transcripts", (int, float))


def test_a_wrong_type_shows_the_value_and_what_was_expected(tmp_path: Path) -> None:
    table = reader(tmp_path)
    with pytest.raises(ConfigError) as err:
        table.get("name", int)
    assert str(err.value) == f"{table.path}:2: 'name' must be an integer, not str 'demo'."
    with pytest.raises(ConfigError, match=r"sweep\.toml:3: 'episodes' must be true or false, not int 3"):
        table.get("episodes", bool)
    with pytest.raises(ConfigError, match=r":11: 'sources' must be a table, not list"):
        table.get("sources", dict)
    sub = table.sub("decoding", table.data["decoding"])
    with pytest.raises(ConfigError, match=r":8: 'decoding\.temperature' must be a string, not float 0\.5"):
        sub.get("temperature", str)


def test_a_key_is_found_in_the_table_being_read_before_anywhere_else(tmp_path: Path) -> None:
    text = ('max_tokens = 1\n[decoding]\nmax_tokens = 2\n[[sources]]\nkind = "pypi"\n'
            '[[sources]]\nkind = "bogus"\n')
    assert line_of(text, "max_tokens") == 1 and line_of(text, "max_tokens", "decoding") == 3
    assert line_of(text, "kind", "sources[0]") == 5 and line_of(text, "kind", "sources[1]") == 7
    assert line_of(text, "kind", "sources[5]") == 5  # no such table: the first assignment anywhere
    path = tmp_path / "m.toml"
    reader = TableReader(path, text, {}).sub("sources[1]", {"kind": "bogus"})
    assert reader.fail("kind", "is wrong").message == f"{path}:7: 'sources[1].kind' is wrong."
