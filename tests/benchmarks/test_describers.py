"""`nlap bench describers`: objects matched by centre, detection counted, confusions drawn, one process each."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from nlap_local.benchmarks.describers import MATCH_RADIUS, Tally, compare_image, match, signed_gap
from nlap_local.perception.description import Extent, ImageDescription, ObjectDescription, Point


def obj(i: int, x: float, y: float, shape: str = "block", texture: str = "red", rotation: int | None = None
        ) -> ObjectDescription:
    return ObjectDescription(i, shape, texture, Point(x, y), Extent(40, 40), rotation)


def test_read_objects_pair_with_the_nearest_true_centre_within_the_radius() -> None:
    truth = [obj(1, 100, 100), obj(2, 300, 100), obj(3, 600, 400)]
    read = [obj(1, 305, 104), obj(2, 102, 98), obj(3, 600 + MATCH_RADIUS + 1, 400), obj(4, 900, 900)]
    assert match(truth, read) == [(0, 1), (1, 0)]
    tally = Tally()
    assert not compare_image(ImageDescription("scene", "scene", tuple(truth)),
                             ImageDescription("scene", "scene", tuple(read)), tally)
    assert (tally.truth, tally.read, tally.matched) == (3, 4, 2)
    summary = tally.to_dict()
    assert summary["precision"] == 0.5 and summary["recall"] == pytest.approx(2 / 3, abs=1e-4)
    assert summary["centre_error"] == pytest.approx((2 * 2**0.5 + (25 + 16) ** 0.5) / 2, abs=1e-3)


def test_names_and_rotations_are_scored_on_matched_objects_only() -> None:
    truth = [obj(1, 100, 100, "letter R", "red", 350), obj(2, 400, 100, "block", "blue", 10)]
    read = [obj(1, 100, 100, "letter R", "red", 5), obj(2, 400, 100, "block", "green", 70)]
    tally = Tally()
    assert compare_image(ImageDescription("s", "scene", tuple(truth)), ImageDescription("s", "scene", tuple(read)),
                         tally)
    assert (tally.shape, tally.texture, tally.rotated, tally.rotation) == (2, 1, 2, 1)
    assert tally.rotation_errors == [("letter R", 360, 15), ("block", 90, -30)]
    assert tally.to_dict()["texture_confusions"] == ["blue -> green: 1"]
    assert signed_gap(5, 350, 360) == 15 and signed_gap(0, 45, 90) == -45


def test_the_cli_measures_each_describer_and_draws_its_confusions(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    done = subprocess.run([sys.executable, "-m", "nlap_local", "bench", "describers", "--describer", "learned",
                           "--describer", "noisy:preset=learned", "--tasks", "rotate", "--seeds", "1",
                           "--out", str(tmp_path), "--json"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    document = json.loads(done.stdout)
    learned, preset = document["results"]
    assert learned["describer"] == "learned" and preset["describer"] == "noisy:preset=learned"
    for result in (learned, preset):
        scene = result["scene"]
        assert scene["precision"] == scene["recall"] == 1.0 and scene["centre_error"] == 0.0
        assert scene["rotated"] == scene["objects"] > 0 and result["peak_rss_mb"] > 50
    assert learned["peak_rss_mb"] > preset["peak_rss_mb"]  # torch and the network live in the learned one only
    assert sorted(Path(p).name for p in document["figures"]) == [
        "learned-shape.png", "learned-texture.png", "noisy-preset-learned-shape.png",
        "noisy-preset-learned-texture.png"]
    assert all(Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in document["figures"])
    assert json.loads((tmp_path / "results.json").read_text()) == document["results"]
    bad = subprocess.run([sys.executable, "-m", "nlap_local", "bench", "describers", "--describer", "nope",
                          "--tasks", "rotate", "--seeds", "1", "--out", str(tmp_path)],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "Unknown describer 'nope'" in bad.stderr and "Traceback" not in bad.stderr
