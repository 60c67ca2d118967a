"""The noisy describer's presets: fitted to the shipped learned weights, drawn exactly as their counts say."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pytest

from nlap_local.eval.describer_training import HELDOUT_SEEDS, PRESET_SEEDS, TRAIN_SEEDS
from nlap_local.perception.base import DescriberError
from nlap_local.perception.error_model import PRESETS, PRIOR, from_dict, load_preset, name_errors
from nlap_local.perception.learned import CARD
from nlap_local.perception.noisy import DRAWS_PER_OBJECT, Noisy, noise_rng
from nlap_local.perception.segments import period_of

if TYPE_CHECKING:
    from .conftest import Case


def test_the_shipped_preset_belongs_to_the_shipped_weights_and_to_seeds_nothing_else_uses() -> None:
    data = json.loads((PRESETS / "learned.json").read_text())
    assert data["weights_sha256"] == json.loads(CARD.read_text())["sha256"], "retrain -> refit: nlap describers fit-preset"
    assert data["seeds"] == [PRESET_SEEDS.start, PRESET_SEEDS.stop - 1] and data["command"].startswith("nlap describers")
    fitted = set(PRESET_SEEDS)
    assert not fitted & set(HELDOUT_SEEDS) and not fitted & set(TRAIN_SEEDS) and min(fitted) >= 500_000
    for group in ("prompt", "scene"):
        objects = sum(row["n"] for row in data["groups"][group]["shape"].values())
        assert objects > 1000 and sum(row["n"] for row in data["groups"][group]["texture"].values()) == objects
    preset = load_preset("learned")
    for model in (preset.prompt, preset.workspace):
        assert 0 < model.shapes.overall < 0.2 and 0 < model.textures.overall < 0.2 and 0 < model.rotation.overall < 1


def test_rates_are_shrunk_toward_the_overall_rate_and_wrong_readings_weighted_by_their_counts() -> None:
    table = {"block": {"n": 96, "read": {"block": 72, "shorter block": 24}},
             "cross": {"n": 4, "read": {"cross": 4}}}
    errors = name_errors(table, lambda name: ("heart", "star") if name == "cross" else ("small block",))
    assert errors.overall == pytest.approx(24 / 100)
    assert errors.error_rate("block") == pytest.approx((24 + PRIOR * 0.24) / (96 + PRIOR))
    assert errors.error_rate("cross") == pytest.approx(PRIOR * 0.24 / (4 + PRIOR))
    assert errors.error_rate("never seen") == pytest.approx(0.24)
    # "block": weights small block 1 (the look-alike mass) and shorter block 24, cut at 1/25.
    assert errors.misread("block", 0.0, ()) == "shorter block"
    assert errors.misread("block", 0.99, ()) == "small block"
    assert errors.misread("cross", 0.2, ()) == "heart" and errors.misread("cross", 0.7, ()) == "star"
    assert errors.misread("unseen", 0.6, ("a", "b")) == "b"


def test_rotation_misses_land_beyond_the_tolerance_and_hits_within_it() -> None:
    data = json.loads((PRESETS / "learned.json").read_text())
    data["groups"]["scene"]["rotation"] = {
        "tolerance": 15, "hit_sigma": 4.0,
        "by_shape": {"letter E": {"n": 1000, "misses": 1000}, "block": {"n": 1000, "misses": 0}}}
    rotation = from_dict(data).workspace.rotation
    assert rotation.misses["letter E"] == pytest.approx((1000 + PRIOR * 0.5) / (1000 + PRIOR))
    rng = np.random.default_rng(0)
    for u, v in rng.random((500, 2)):
        turned = rotation.turn("letter E", 100, 360, u, v)
        gap = min((turned - 100) % 360, (100 - turned) % 360)
        assert (15 < gap <= 180) if u < rotation.misses["letter E"] else gap <= 15
        hit = rotation.turn("block", 40, 90, u, v)
        assert 0 <= hit < 90 and (abs(hit - 40) <= 15 if u >= rotation.misses["block"] else abs(hit - 40) > 15)
    assert rotation.turn("round", 7, 0, 0.0, 0.5) == 7


def test_a_preset_changes_names_and_rotations_only_and_is_seeded(cases: list[Case]) -> None:
    noisy = Noisy(preset="learned")
    changed = 0
    for case in cases:
        clean = case.description
        once = noisy.corrupt(clean, noise_rng(case.seed))
        assert once == noisy.corrupt(clean, noise_rng(case.seed))
        assert [(o.id, o.position, o.size) for o in once.objects] == [(o.id, o.position, o.size) for o in clean.objects]
        for before, after in zip(clean.objects, once.objects, strict=True):
            changed += (before.shape, before.texture, before.rotation) != (after.shape, after.texture, after.rotation)
            if before.rotation is not None and period_of(before.shape):
                assert 0 <= (after.rotation or 0) < period_of(before.shape)
    assert changed > 0


def test_the_preset_draws_its_measured_error_rate() -> None:
    """Many draws of one object: the share misread is the preset's rate for that name (binomial bounds)."""
    from nlap_local.perception.description import ObjectDescription

    preset = load_preset("learned")
    noisy = Noisy(preset="learned")
    obj = ObjectDescription(1, "letter R", "red", None, None, None)
    rng = np.random.default_rng(1)
    n = 4000
    for workspace, model in ((False, preset.prompt), (True, preset.workspace)):
        wrong = sum(noisy.corrupt_object(obj, rng.random(DRAWS_PER_OBJECT), False, workspace=workspace).shape  # type: ignore[union-attr]
                    != "letter R" for _ in range(n))
        p = model.shapes.error_rate("letter R")
        assert abs(wrong / n - p) < 4 * (p * (1 - p) / n) ** 0.5 + 1e-9, workspace


def test_a_preset_and_the_options_it_sets_are_not_combined() -> None:
    with pytest.raises(DescriberError, match="sets its own p_shape"):
        Noisy(preset="learned", p_shape=0.1)
    with pytest.raises(DescriberError, match="no preset 'nope'") as raised:
        Noisy(preset="nope")
    assert "learned" in str(raised.value.hint)
    assert Noisy(preset="learned", sigma=8.0).sigma == 8.0


def test_records_name_the_preset_file_and_the_weights_they_were_drawn_with() -> None:
    import hashlib

    from nlap_local.eval.fingerprint import describer_options

    options = describer_options("noisy:preset=learned,base=learned")
    assert options["preset"] == "learned"
    assert options["provenance"]["preset_sha256"] == hashlib.sha256((PRESETS / "learned.json").read_bytes()).hexdigest()
    assert options["provenance"]["base"] == {"weights_sha256": json.loads(CARD.read_text())["sha256"]}
    assert "provenance" not in describer_options("ground_truth")
