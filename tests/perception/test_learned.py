"""The learned describer: shipped weights that verify, held-out accuracy above its floor, conformance, no torch."""

from __future__ import annotations

import builtins
import json
import shutil
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("torch")

from nlap_local.benchmarks.describers import measure
from nlap_local.eval.benches import get_bench
from nlap_local.eval.describer_training import HELDOUT_SEEDS, TRAIN_SEEDS, collect, score
from nlap_local.perception import describe
from nlap_local.perception.base import DescriberError
from nlap_local.perception.check import check_describer
from nlap_local.perception.learned import CARD, EXTRA, WEIGHTS, network
from nlap_local.perception.learned_net import sha256_of

# The shipped weights' accuracy on the first held-out seed of every task at every level, less a margin for
# the last digits of other machines' float arithmetic. Raise them when better weights ship.
FLOOR = {"shape": 0.98, "texture": 0.95, "rotation_within_15": 0.85}  # measured 0.9965, 0.9688, 0.9091 (33)
TASKS = ("visual_manipulation", "rotate", "twist", "sweep_without_exceeding")


def test_the_shipped_weights_match_their_card() -> None:
    card = json.loads(CARD.read_text())
    assert card["sha256"] == sha256_of(WEIGHTS)
    assert card["train_seeds"] == [TRAIN_SEEDS.start, TRAIN_SEEDS.stop - 1]
    assert card["heldout_seeds"] == [HELDOUT_SEEDS.start, HELDOUT_SEEDS.stop - 1]
    assert card["command"].startswith("nlap describers train") and card["torch"]
    assert WEIGHTS.stat().st_size < 4_000_000
    _, shapes, textures = network(str(WEIGHTS))
    assert "letter M" in shapes and "gray" in textures


def test_weights_that_do_not_match_their_card_are_refused(tmp_path: Path) -> None:
    weights = tmp_path / WEIGHTS.name
    shutil.copy(WEIGHTS, weights)
    shutil.copy(CARD, weights.with_suffix(".json"))
    data = bytearray(weights.read_bytes())
    data[-1] ^= 1
    weights.write_bytes(bytes(data))
    with pytest.raises(DescriberError, match="do not match the sha256"):
        network(str(weights))
    weights.with_suffix(".json").unlink()
    with pytest.raises(DescriberError, match="missing"):
        network(str(weights))


def test_held_out_accuracy_stays_above_its_floor() -> None:
    held = collect(get_bench("kit"), HELDOUT_SEEDS[:1])
    accuracy = score(held, network(str(WEIGHTS))[0])
    assert accuracy["all"]["objects"] > 250
    for key, floor in FLOOR.items():
        assert accuracy["all"][key] >= floor, (key, accuracy)


def test_it_passes_the_conformance_checks() -> None:
    report = check_describer("learned", get_bench("kit"), TASKS, seeds=(0,))
    assert report.ok, report.failures
    assert {r.check for r in report.results} == {"privileged", "deterministic", "passive", "well_formed",
                                                 "pictures", "scene"}


def test_centres_sizes_and_listing_order_are_ground_truths() -> None:
    measured = measure("learned", HELDOUT_SEEDS[:1], TASKS)
    assert measured.images > 10
    assert measured.aligned == measured.images


def test_it_reads_pixels_only_and_keeps_no_labels() -> None:
    with get_bench("kit").open("rotate", "L1", HELDOUT_SEEDS[0]) as opened:
        description = describe(opened.view, "learned", privileged=opened.privileged)
    assert description.id_to_key == {}
    assert all(o.rotation is not None for o in description.environment.objects)
    assert set(description.id_to_segm) == set(description.scene_ids)


def test_without_torch_it_names_the_extra_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    real = builtins.__import__

    def no_torch(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "torch" or name.startswith("torch."):
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    network.cache_clear()
    monkeypatch.setattr(builtins, "__import__", no_torch)
    try:
        with pytest.raises(DescriberError, match=rf"pip install -e '\.\[{EXTRA}\]'"):
            network(str(WEIGHTS))
    finally:
        monkeypatch.undo()
        network.cache_clear()


def test_binned_rotation_decodes_the_winning_bin_refined_by_its_neighbours() -> None:
    import torch

    from nlap_local.perception.learned_net import PERIODS, decode_rotation, rotation_bin_targets

    bins = 24
    turn = [0.0] * (bins * len(PERIODS))
    k = PERIODS.index(360)
    turn[k * bins + 6] = 5.0  # bin 6 of 24: 90 degrees for a letter
    assert decode_rotation("letter R", turn, bins) == 90
    turn[k * bins + 7] = 5.0  # as sure of 105: halfway
    assert decode_rotation("letter R", turn, bins) in (97, 98)
    turn = [0.0] * (bins * len(PERIODS))
    turn[PERIODS.index(90) * bins + 23] = 5.0  # a block's last bin of 90 degrees wraps toward 0
    assert decode_rotation("block", turn, bins) in (86, 87, 88)
    index, target, used = rotation_bin_targets(torch.tensor([90.0, 44.0, 0.0]), torch.tensor([360, 90, 0]), bins)
    assert index.tolist()[:2] == [k, PERIODS.index(90)] and target.tolist()[:2] == [6, 12]
    assert used.tolist() == [True, True, False]


def test_saved_weights_are_the_same_bytes_every_time(tmp_path: Path) -> None:
    """safetensors writes its metadata map in a new order each time; save() rewrites the header sorted."""
    from nlap_local.perception.learned_net import load, save

    model, shapes, textures = load(WEIGHTS)
    digests = {save(model, shapes, textures, tmp_path / f"w{i}.safetensors") for i in range(4)}
    assert digests == {sha256_of(WEIGHTS)}
