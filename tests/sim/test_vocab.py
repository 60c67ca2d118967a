"""The shape and texture vocabularies match spec section 3, and stay importable without PyBullet."""

from __future__ import annotations

import subprocess
import sys

import pytest

from nlap_local.sim import vocab


def test_texture_counts_and_order() -> None:
    assert len(vocab.TEXTURES) == 82
    assert len(vocab.NORMAL_TEXTURES) == 49
    assert len(vocab.DARK_TEXTURES) == 33
    assert len(vocab.LIGHT_DARK_TEXTURES) == 66
    first = vocab.NORMAL_TEXTURES[:24]
    assert first[:10] == vocab.NAMED_PATTERNS
    assert first[-1] == "red and purple polka dot"
    assert vocab.NORMAL_TEXTURES[24] == "yellow and green polka dot"
    assert vocab.NORMAL_TEXTURES[-9:] == ("blue", "red", "green", "orange", "yellow", "purple", "pink", "cyan", "olive")


@pytest.mark.parametrize(("name", "rgb"), [
    ("dark blue", (42.3, 65.6, 90.5)), ("dark red", (178.5, 60.9, 62.3)), ("dark green", (48.7, 92.5, 43.2)),
    ("dark orange", (165.5, 97.1, 29.4)), ("dark yellow", (160.5, 136.1, 48.8)), ("dark purple", (99.5, 69.0, 91.0)),
    ("dark pink", (178.5, 109.9, 116.9)), ("dark cyan", (68.7, 106.5, 103.6)), ("olive", (128, 128, 0)),
])
def test_colour_values_match_the_spec_table(name: str, rgb: tuple[float, float, float]) -> None:
    got = vocab.TEXTURES[name].rgb
    assert got is not None
    assert max(abs(a - b) for a, b in zip(got, rgb, strict=True)) <= 0.11


def test_shape_roles() -> None:
    assert len(vocab.DRAGGED_SHAPES) == 21
    assert set(vocab.BASE_SHAPES) == {"bowl", "frame", "container", "square", "pallet", "pan"}
    assert all(vocab.SHAPES[s].fixed for s in (*vocab.BASE_SHAPES, *vocab.PROP_SHAPES))
    assert not any(vocab.SHAPES[s].fixed for s in vocab.DRAGGED_SHAPES)
    assert vocab.SHAPES["frame"].novel_name == "zone"
    assert vocab.SHAPES["letter M"].nominal_size == (0.136, 0.136, 0.034)


def test_lighter_darker_partners() -> None:
    assert vocab.lighter_darker("red swirl") == "dark red swirl"
    assert vocab.lighter_darker("dark blue and purple stripe") == "blue and purple stripe"
    assert vocab.lighter_darker("olive") is None
    assert vocab.lighter_darker("red paisley") is None


def test_vocab_and_package_import_without_pybullet() -> None:
    code = "import sys, nlap_local.sim, nlap_local.sim.vocab, nlap_local.sim.camera; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
