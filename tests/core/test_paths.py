"""Cache and data folders: $NLAP_HOME and $NLAP_<NAME>_DIR overrides, and the unwritable-cache error."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from nlap_local.core import paths
from nlap_local.core.errors import CacheError
from nlap_local.core.paths import cache_writes, data_dir, models_cache_dir, nlap_home


def test_nlap_home_honours_the_environment(nlap_home: Path) -> None:
    assert paths.nlap_home() == nlap_home
    assert models_cache_dir() == nlap_home / "models"


def test_nlap_home_expands_the_user_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("NLAP_HOME", "~/elsewhere")
    assert nlap_home() == tmp_path / "elsewhere"


@pytest.mark.parametrize("value", [None, ""])
def test_without_nlap_home_the_cache_is_under_the_user_cache(value: str | None, tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    if value is None:
        monkeypatch.delenv("NLAP_HOME", raising=False)
    else:
        monkeypatch.setenv("NLAP_HOME", value)
    assert nlap_home() == tmp_path / ".cache" / "nlap-local"
    assert models_cache_dir() == tmp_path / ".cache" / "nlap-local" / "models"


def test_data_folders_default_to_the_checkout(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NLAP_PROMPTS_DIR", raising=False)
    assert paths.PACKAGE_DIR == paths.REPO_DIR / "nlap_local"
    assert data_dir("prompts") == paths.REPO_DIR / "prompts"
    assert (data_dir("prompts") / "conditions").is_dir()


def test_a_data_folder_is_overridden_by_its_own_variable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NLAP_PROMPTS_DIR", str(tmp_path / "my-prompts"))
    monkeypatch.delenv("NLAP_MODELS_DIR", raising=False)
    assert data_dir("prompts") == tmp_path / "my-prompts"
    assert data_dir("models") == paths.REPO_DIR / "models"  # one variable per folder
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("NLAP_MODELS_DIR", "~/catalog")
    assert data_dir("models") == tmp_path / "catalog"


def test_a_failed_cache_write_says_where_and_how_to_move_the_cache(nlap_home: Path) -> None:
    blocker = nlap_home.parent / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(CacheError) as err, cache_writes("a texture image"):
        (blocker / "sim").mkdir(parents=True)
    message = str(err.value)
    assert message.startswith(f"Cannot write a texture image into the cache folder {nlap_home} (NLAP_HOME): "
                              f"Not a directory ({blocker / 'sim'}).")
    assert err.value.hint == "Set NLAP_HOME to a folder you can write to, or fix this one's permissions."
    assert isinstance(err.value.__cause__, NotADirectoryError) and err.value.exit_code == 1


def test_the_default_cache_says_that_nlap_home_moves_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NLAP_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    with pytest.raises(CacheError) as err, cache_writes("a collision mesh"):
        raise OSError(errno.ENOSPC, "No space left on device")
    assert str(err.value).startswith(
        f"Cannot write a collision mesh into the cache folder {tmp_path / '.cache' / 'nlap-local'} "
        "(the default cache; NLAP_HOME moves it): No space left on device.")


def test_an_os_error_without_strerror_still_reads_well(nlap_home: Path) -> None:
    with pytest.raises(CacheError, match=r"\(NLAP_HOME\): disk went away\. Set NLAP_HOME"), cache_writes("x"):
        raise OSError("disk went away")


def test_other_errors_pass_through_unchanged(nlap_home: Path) -> None:
    with pytest.raises(ValueError, match="not an I/O problem"), cache_writes("x"):
        raise ValueError("not an I/O problem")
