"""The reference pictures in fixtures/sim still match what the simulator draws (a guard against geometry,
texture or camera regressions; regenerate with `nlap sim render --seed 0 --scenes 1 --out fixtures/sim`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nlap_local.core.paths import data_dir
from nlap_local.sim.sheets import write_renders

REFERENCE = data_dir("fixtures") / "sim"
NAMES = ["shapes.png", "textures.png", "scene0_front.png", "scene0_top.png", "scene0_top_segm.png"]


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("renders")
    write_renders(out, seed=0, scenes=1)
    return out


@pytest.mark.parametrize("name", NAMES)
def test_reference_picture_is_current(fresh: Path, name: str) -> None:
    want = np.asarray(Image.open(REFERENCE / name).convert("RGB"), dtype=float)
    got = np.asarray(Image.open(fresh / name).convert("RGB"), dtype=float)
    assert got.shape == want.shape
    # exact pixels are not the interface, so allow rendering noise but not a changed picture
    assert np.abs(got - want).mean() < 1.0
    assert (np.abs(got - want).max(axis=2) > 40).mean() < 0.002
