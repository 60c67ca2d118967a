"""The noisy describer: no noise equals its base, a seed fixes the errors, each error kind does what it says."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import pytest

from nlap_local.core.errors import NlapError, UnknownNameError
from nlap_local.perception import DESCRIBERS, describer
from nlap_local.perception.confusion import SHAPE_GROUPS, confusable_shapes, confusable_textures
from nlap_local.perception.description import EpisodeDescription
from nlap_local.perception.noisy import Noisy, noise_rng
from nlap_local.sim.vocab import EXTRA_TEXTURES, SHAPES, TEXTURES
from nlap_local.tasks import get_task
from tests.sides import described

if TYPE_CHECKING:
    from .conftest import Case


def corrupt(clean: EpisodeDescription, seed: int = 0, **noise: float) -> EpisodeDescription:
    return Noisy(**noise).corrupt(clean, noise_rng(seed))  # type: ignore[arg-type]


def same(a: EpisodeDescription, b: EpisodeDescription) -> bool:
    return a == b and a.to_text() == b.to_text() and a.id_to_segm == b.id_to_segm and a.id_to_key == b.id_to_key


def test_no_noise_equals_the_base(cases: list[Case]) -> None:
    for case in cases:
        assert same(corrupt(case.description, case.seed), case.description), case.task


def test_no_noise_through_the_registry_equals_ground_truth() -> None:
    task = get_task("follow_order")
    with task.build(task.sample(3, "L1")) as episode:
        assert same(described(task, episode, "noisy", seed=5), described(task, episode))
        noisy = described(task, episode, "noisy", seed=5, p_texture="0.5", p_shape=0.5, sigma="20", p_drop=0.2)
        assert same(described(task, episode, "noisy", seed=5, p_texture=0.5, p_shape=0.5, sigma=20, p_drop=0.2), noisy)
        assert noisy.to_text() != described(task, episode).to_text()


def test_a_seed_fixes_the_errors_and_another_seed_changes_them(cases: list[Case]) -> None:
    noise = {"p_texture": 0.3, "p_shape": 0.3, "sigma": 16.0, "p_drop": 0.2}
    texts = {s: "".join(corrupt(c.description, s, **noise).to_text() for c in cases) for s in (1, 1, 2)}
    assert "".join(corrupt(c.description, 1, **noise).to_text() for c in cases) == texts[1]
    assert texts[1] != texts[2]


def test_wrong_names_come_from_the_confusable_ones(cases: list[Case]) -> None:
    changed = 0
    for case in cases:
        clean = case.description
        noisy = corrupt(clean, case.seed, p_texture=1.0, p_shape=1.0)
        for a, b in zip(clean.objects, noisy.objects, strict=True):
            assert b.texture in confusable_textures(a.texture) and b.shape in confusable_shapes(a.shape)
            assert (a.id, a.position, a.size) == (b.id, b.position, b.size)
            changed += 1
    assert changed > 300


def test_jitter_moves_positions_by_about_sigma_and_stays_in_space(cases: list[Case]) -> None:
    moves = []
    for case in cases:
        noisy = corrupt(case.description, case.seed, sigma=24.0)
        for a, b in zip(case.description.objects, noisy.objects, strict=True):
            assert (a.shape, a.texture, a.size) == (b.shape, b.texture, b.size)
            if a.position is None:
                assert b.position is None
                continue
            assert b.position is not None and 0 <= b.position.x <= 2048 and 0 <= b.position.y <= 1024
            moves += [b.position.x - a.position.x, b.position.y - a.position.y]
    assert len(moves) > 400
    spread = (sum(m * m for m in moves) / len(moves)) ** 0.5
    assert 20 < spread < 28


def test_drops_only_hit_scene_images_and_ids_are_renumbered(cases: list[Case]) -> None:
    for case in cases:
        noisy = corrupt(case.description, case.seed, p_drop=1.0)
        assert noisy.environment.objects == () and noisy.id_to_segm == {}
        for a, b in zip(case.description.prompt_images, noisy.prompt_images, strict=True):
            assert len(b.objects) == (len(a.objects) if a.kind == "object" else 0)
    for case in cases:
        noisy = corrupt(case.description, case.seed, p_drop=0.5)
        assert [o.id for o in noisy.objects] == list(range(1, len(noisy.objects) + 1))
        kept = {case.description.id_to_key[i]: b for i, b in case.description.id_to_segm.items()}
        for new_id, body in noisy.id_to_segm.items():
            assert kept[noisy.id_to_key[new_id]] == body  # the side maps follow the renumbering


def test_error_kinds_use_common_random_numbers(cases: list[Case]) -> None:
    """Adding name errors does not change which objects are dropped or how far they move."""
    for case in cases[:10]:
        a = corrupt(case.description, 3, sigma=16.0, p_drop=0.3)
        b = corrupt(case.description, 3, sigma=16.0, p_drop=0.3, p_texture=0.9)
        assert [(o.id, o.position) for o in a.objects] == [(o.id, o.position) for o in b.objects]


def test_confusable_names_are_in_the_vocabulary_and_never_the_name_itself() -> None:
    for shape in SHAPES:
        out = confusable_shapes(shape)
        assert out and shape not in out and set(out) <= set(SHAPES)
    assert {s for group in SHAPE_GROUPS for s in group} <= set(SHAPES)
    names = {**TEXTURES, **EXTRA_TEXTURES}
    for texture in names:
        out = confusable_textures(texture)
        assert out and texture not in out and set(out) <= set(names), texture
    assert "dark red" in confusable_textures("red") and "red" in confusable_textures("dark red")
    assert "red and yellow polka dot" in confusable_textures("red and yellow stripe")


def test_bad_options_are_one_paragraph_errors() -> None:
    with pytest.raises(UnknownNameError, match="Did you mean 'p_texture'"):
        describer("noisy", p_textur=0.1)
    with pytest.raises(UnknownNameError, match="Did you mean 'noisy'"):
        describer("noisey")
    for bad in ({"p_drop": 1.5}, {"sigma": -1.0}, {"p_shape": "lots"}, {"base": "noisy"}):
        with pytest.raises(NlapError):
            describer("noisy", **bad)
    with pytest.raises(NlapError, match="rotation"):
        describer("ground_truth", rotation="maybe")
    assert set(DESCRIBERS) == {"ground_truth", "noisy", "learned", "pixels", "vlm"}
    assert dataclasses.is_dataclass(describer("noisy")) and describer("gt") == describer("ground_truth")


def test_rotation_noise_turns_reported_rotations_only(cases: list[Case]) -> None:
    turned = 0
    for case in (c for c in cases if c.task in ("rotate", "twist")):
        noisy = corrupt(case.description, case.seed, sigma_rotation=20.0)
        for a, b in zip(case.description.objects, noisy.objects, strict=True):
            assert (a.position, a.shape, a.texture) == (b.position, b.shape, b.texture)
            assert (a.rotation is None) == (b.rotation is None)
            if a.rotation is not None and b.rotation is not None:
                assert 0 <= b.rotation < 360
                turned += a.rotation != b.rotation
    assert turned > 10


def test_the_same_seed_in_another_task_or_level_draws_other_errors() -> None:
    streams = [noise_rng(3, task, level).random(8).tolist()
               for task, level in (("rotate", "L1"), ("twist", "L1"), ("rotate", "L2"))]
    assert streams[0] != streams[1] and streams[0] != streams[2]
    assert noise_rng(3, "rotate", "L1").random(8).tolist() == streams[0]
