"""`nlap sim render` writes the PNGs it lists; `nlap bench sim --json` prints one JSON document."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner
from PIL import Image

from nlap_local.cli.bench import bench
from nlap_local.cli.sim import sim


def test_render_writes_scenes_and_sheets(tmp_path: Path) -> None:
    result = CliRunner().invoke(sim, ["render", "--seed", "1", "--out", str(tmp_path), "--scenes", "1", "--json"])
    assert result.exit_code == 0, result.output
    files = [Path(p) for p in json.loads(result.stdout)["files"]]
    names = {p.name for p in files}
    assert {"scene0_front.png", "scene0_top.png", "scene0_top_segm.png", "shapes.png", "textures.png"} <= names
    for path in files:
        with Image.open(path) as img:
            assert img.size[0] >= 256
    with Image.open(tmp_path / "scene0_front.png") as img:
        assert img.size == (512, 256)


def test_bench_sim_json_is_one_document() -> None:
    result = CliRunner().invoke(bench, ["sim", "--reps", "1", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    names = [row["name"] for row in doc["rows"]]
    assert any("pick-and-place" in n for n in names) and any("sweep" in n for n in names)
    assert all(row["median_ms"] > 0 for row in doc["rows"]) and doc["peak_rss_mb"] > 0


def test_help_is_available() -> None:
    for args in (["--help"], ["render", "--help"]):
        assert CliRunner().invoke(sim, args).exit_code == 0
