"""The kit's error types: message plus hint, exit codes, and pickling across worker processes."""

from __future__ import annotations

import pickle

import pytest

from nlap_local.core.errors import (
    CacheError,
    ConfigError,
    FetchError,
    MissingExtraError,
    ModelFileError,
    NlapError,
    UnknownNameError,
)


def test_the_hint_is_appended_as_the_last_sentence() -> None:
    error = NlapError("The file is gone.", hint="Fetch it again.")
    assert str(error) == "The file is gone. Fetch it again."
    assert (error.message, error.hint) == ("The file is gone.", "Fetch it again.")


def test_without_a_hint_the_message_stands_alone() -> None:
    assert str(NlapError("Plain.")) == "Plain."
    assert str(NlapError("Plain.", hint="")) == "Plain."


@pytest.mark.parametrize("kind, code", [(NlapError, 1), (ModelFileError, 1), (CacheError, 1), (FetchError, 1),
                                        (UnknownNameError, 2), (ConfigError, 2)])
def test_usage_mistakes_exit_2_and_failures_exit_1(kind: type[NlapError], code: int) -> None:
    assert issubclass(kind, NlapError)
    assert kind("x").exit_code == code


def test_a_missing_extra_names_the_package_and_the_extra_to_install() -> None:
    error = MissingExtraError("llama_cpp", "llama", "The llama.cpp backend")
    assert error.message == "The llama.cpp backend needs the Python package 'llama_cpp', which is not installed."
    assert "pip install 'nlap-local[llama]'" in str(error)
    assert (error.module, error.extra, error.exit_code) == ("llama_cpp", "llama", 1)


def test_pickling_keeps_message_hint_and_extra_attributes() -> None:
    # a baseline worker's error reaches the parent through pickle; subclasses take other __init__ arguments
    extra = pickle.loads(pickle.dumps(MissingExtraError("torch", "hf", "The transformers backend")))
    assert type(extra) is MissingExtraError
    assert (extra.module, extra.extra) == ("torch", "hf")
    assert str(extra) == str(MissingExtraError("torch", "hf", "The transformers backend"))
    unknown = UnknownNameError("Unknown task 'rotat'.", hint="Did you mean 'rotate'?")
    unknown.name = "rotat"
    back = pickle.loads(pickle.dumps(unknown))
    assert (type(back), str(back), back.name, back.exit_code) == (UnknownNameError, str(unknown), "rotat", 2)
    assert back.args == ("Unknown task 'rotat'.",)
