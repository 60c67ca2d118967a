"""The pixels describer: objects found in RGB alone, read by the learned CNN, its text blind to segmentation."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from nlap_local.env.view import FRONT_VIEW, NO_SEGMENT, TOP_VIEW, VIEWS, CameraImage, EpisodeView, PromptView
from nlap_local.perception.base import DescriberError
from nlap_local.perception.pixels import background, components, objects_in, top_partners


def test_components_are_4_connected_and_numbered_from_their_first_pixel() -> None:
    mask = np.zeros((6, 8), bool)
    mask[0, 0:3] = True  # one piece
    mask[1, 3] = True  # touches the first only diagonally: its own piece
    mask[3:6, 1] = True
    mask[5, 1:7] = True  # an L joined to the column
    labels = components(mask)
    assert labels[0, 0] == labels[0, 2] == 1
    assert labels[1, 3] == 1 * 8 + 3 + 1
    assert labels[3, 1] == labels[5, 6] == 3 * 8 + 1 + 1
    assert (labels[~mask] == 0).all() and len(np.unique(labels[mask])) == 3


def test_a_spiral_converges_to_one_component() -> None:
    """A long winding piece (worst case for label propagation) still ends as one label."""
    mask = np.zeros((21, 21), bool)
    mask[0, :] = mask[:, 20] = mask[20, :] = mask[2:, 0] = mask[2, :18] = mask[2:18, 18] = True
    mask[18, 2:19] = mask[4:19, 2] = mask[4, 2:16] = True
    labels = components(mask)
    assert len(np.unique(labels[mask])) == 1 and labels[0, 0] == 1


def test_objects_differ_from_the_empty_table_and_noise_is_dropped() -> None:
    empty = np.full((16, 32, 3), 48, np.uint8)
    rgb = empty.copy()
    rgb[2:6, 20:26] = (200, 30, 30)
    rgb[8:12, 3:9] = (60, 60, 200)
    rgb[14, 30] = (255, 255, 255)  # one stray pixel
    rgb[0, 0] = (60, 48, 48)  # within the threshold of the table
    labels = objects_in(rgb, empty, threshold=24, min_pixels=4)
    assert labels.max() == 2 and (labels[2:6, 20:26] == 1).all() and (labels[8:12, 3:9] == 2).all()
    assert labels[14, 30] == 0 and labels[0, 0] == 0
    with pytest.raises(DescriberError, match="empty-table picture is 32 x 16"):
        objects_in(rgb[:8], empty, 24, 4)


def test_each_front_object_is_paired_with_the_top_object_under_it() -> None:
    pytest.importorskip("torch")
    from nlap_local.eval.benches import get_bench

    with get_bench("kit").open("rearrange", "L1", 600_000) as opened:
        now = opened.view.observe((FRONT_VIEW, TOP_VIEW))
        bodies = sorted(dict(opened.privileged.scene_labels()))  # type: ignore[union-attr]
    front = np.where(now[FRONT_VIEW].segm == NO_SEGMENT, 0, now[FRONT_VIEW].segm.astype(np.int32) + 1)
    top = np.where(now[TOP_VIEW].segm == NO_SEGMENT, 0, now[TOP_VIEW].segm.astype(np.int32) + 1)
    objects = [body + 1 for body in bodies]  # the true masks, shifted so that 0 is nothing
    assert len(objects) >= 2
    pairs = top_partners(np.where(np.isin(front, objects), front, 0), np.where(np.isin(top, objects), top, 0))
    assert pairs == {k: k for k in objects}


class Scrambled:
    """An episode view whose segmentation images are noise: what the pixels describer must not need."""

    def __init__(self, view: EpisodeView) -> None:
        self._view = view
        self._rng = np.random.default_rng(0)
        self.bench, self.task, self.level, self.seed, self.facts = view.bench, view.task, view.level, view.seed, view.facts

    def _scramble(self, image: CameraImage) -> CameraImage:
        return dataclasses.replace(image, segm=self._rng.integers(0, 255, image.segm.shape, dtype=np.uint8))

    @property
    def prompt(self) -> PromptView:
        pictures = tuple(dataclasses.replace(p, views={k: self._scramble(v) for k, v in p.views.items()})
                         for p in self._view.prompt.pictures)
        return dataclasses.replace(self._view.prompt, pictures=pictures)

    def observe(self, views: Sequence[str] = VIEWS) -> dict[str, CameraImage]:
        return {k: self._scramble(v) for k, v in self._view.observe(views).items()}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._view, name)


def test_its_text_never_reads_segmentation() -> None:
    pytest.importorskip("torch")
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception import describe

    for task in ("visual_manipulation", "rotate"):
        with get_bench("kit").open(task, "L1", 600_001) as opened:
            plain = describe(opened.view, "pixels")
            blind = describe(Scrambled(opened.view), "pixels")  # type: ignore[arg-type]
        assert plain.to_text() == blind.to_text() and plain.environment.objects


def test_it_passes_the_conformance_checks_and_finds_objects_where_ground_truth_does() -> None:
    pytest.importorskip("torch")
    from nlap_local.benchmarks.describers import measure
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception.check import check_describer

    tasks = ("visual_manipulation", "rotate", "twist", "sweep_without_exceeding")
    report = check_describer("pixels", get_bench("kit"), tasks, seeds=(0,))
    assert report.ok, report.failures
    scene = measure("pixels", [600_000], tasks).groups["scene"]
    assert scene.matched / scene.truth >= 0.8 and scene.matched / scene.read >= 0.8, scene.to_dict()
    assert scene.centre_error / scene.positioned < 16  # two front pixels


def test_a_bench_without_an_empty_table_picture_says_how_to_make_one() -> None:
    with pytest.raises(DescriberError, match="no empty-table picture") as raised:
        background("nope", FRONT_VIEW)
    assert "nlap describers fit-background --bench nope" in str(raised.value)


def test_the_shipped_empty_table_pictures_are_what_the_kit_renders_now() -> None:
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.describer_training import empty_workspace

    rendered = empty_workspace(get_bench("kit"))
    for camera in (FRONT_VIEW, TOP_VIEW):
        assert np.array_equal(background("kit", camera), rendered[camera]), "rerun nlap describers fit-background"
        colours = np.unique(rendered[camera].reshape(-1, 3), axis=0)
        assert len(colours) == 2  # the table and the plane around it, nothing else
