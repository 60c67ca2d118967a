"""The ground-truth describer reports what the front images show: names, ids, positions, sizes, rotations."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pytest

from nlap_local.perception.ground_truth import Subject, describe_image
from nlap_local.perception.segments import Numbering, listing_rng, mask_of
from nlap_local.perception.space import object_to_table, space_to_pixel
from nlap_local.tasks import get_task
from nlap_local.tasks.spec import ObjectSpec, TablePose
from tests.sides import described

if TYPE_CHECKING:
    from .conftest import Case


def test_ids_run_from_one_in_listing_order_prompt_objects_then_frames_then_scene(cases: list[Case]) -> None:
    for case in cases:
        d = case.description
        assert [o.id for o in d.objects] == list(range(1, len(d.objects) + 1)), case.task
        kinds = [image.kind for image in d.prompt_images]
        assert kinds == sorted(kinds, key=lambda k: k != "object"), case.task  # object images before frames
        frames = [image.name for image in d.prompt_images if image.kind == "scene"]
        in_prompt = [a.name for a in case.spec.prompt.assets if a.kind == "scene"]
        assert frames == in_prompt
        assert {image.name for image in d.prompt_images} == {a.name for a in case.spec.prompt.assets}
        assert d.environment.name == "environment" and d.environment.kind == "scene"
        assert d.scene_ids == tuple(o.id for o in d.environment.objects)
        assert set(d.id_to_key) == {o.id for o in d.objects}


def test_names_come_from_the_spec_and_the_body_map_is_right(cases: list[Case]) -> None:
    for case in cases:
        d = case.description
        assert sorted(d.id_to_segm) == sorted(d.scene_ids)
        assert len(set(d.id_to_segm.values())) == len(d.id_to_segm)
        for obj in d.environment.objects:
            spec = case.bodies[d.id_to_segm[obj.id]]
            assert (obj.shape, obj.texture, d.id_to_key[obj.id]) == (spec.shape, spec.texture, spec.key)
        for image in d.prompt_images:
            shown = {o.key: o for o in case.prompt_bodies[image.name].values()}
            for obj in image.objects:
                spec = shown[d.id_to_key[obj.id]]
                assert (obj.shape, obj.texture) == (spec.shape, spec.texture)


def test_every_visible_object_is_listed_and_nothing_else(cases: list[Case]) -> None:
    for case in cases:
        visible = {b for b in case.bodies if (case.front == b).any()}
        assert set(case.description.id_to_segm.values()) == visible, case.task
    assert sum(len(c.description.scene_ids) for c in cases) >= 3 * len(cases)


def test_object_images_have_a_size_and_no_position(cases: list[Case]) -> None:
    for case in cases:
        for image in case.description.prompt_images:
            for obj in image.objects:
                assert obj.size is not None and obj.size.width > 0 and obj.size.height > 0
                assert (obj.position is None) == (image.kind == "object")


def _in_bounding_box(obj_position: tuple[float, float], segm: np.ndarray, body: int) -> bool:
    row, col = space_to_pixel(*obj_position)
    rows, cols = np.nonzero(segm == body)
    # positions are rounded to whole LLM units: 1/8 pixel
    return bool(rows.min() - 0.07 <= row <= rows.max() + 0.07 and cols.min() - 0.07 <= col <= cols.max() + 0.07)


def test_positions_lie_inside_the_mask_bounding_box_and_sizes_are_its_extent(cases: list[Case]) -> None:
    checked = 0
    for case in cases:
        d = case.description
        for obj in d.environment.objects:
            body = d.id_to_segm[obj.id]
            assert obj.position is not None and obj.size is not None
            assert _in_bounding_box((obj.position.x, obj.position.y), case.front, body), (case.task, obj)
            rows, cols = np.nonzero(case.front == body)
            assert (obj.size.width, obj.size.height) == (8 * (np.ptp(cols) + 1), 8 * (np.ptp(rows) + 1))
            checked += 1
        for image in d.prompt_images:
            by_key = {o.key: b for b, o in case.prompt_bodies[image.name].items()}
            for obj in image.objects:
                if obj.position is not None:
                    body = by_key[d.id_to_key[obj.id]]
                    assert _in_bounding_box((obj.position.x, obj.position.y), case.prompt_front[image.name], body)
                    checked += 1
    assert checked > 200


def _isolated(segm: np.ndarray, body: int, others: list[int]) -> bool:
    """No other task object touches the body's mask (so nothing occludes it, nor does it rest on anything)."""
    mask = segm == body
    grown = mask.copy()
    grown[1:] |= mask[:-1]
    grown[:-1] |= mask[1:]
    grown[:, 1:] |= mask[:, :-1]
    grown[:, :-1] |= mask[:, 1:]
    return not (grown & np.isin(segm, [b for b in others if b != body])).any()


def test_positions_map_back_to_the_table_within_one_centimetre(cases: list[Case]) -> None:
    """Through the camera model at the object's centroid height, onto its footprint's area centroid."""
    errors = []
    for case in cases:
        d = case.description
        for obj in d.environment.objects:
            body = d.id_to_segm[obj.id]
            if not _isolated(case.front, body, list(case.bodies)) or case.bodies[body].scale != (1.0, 1.0, 1.0):
                continue
            assert obj.position is not None
            x, y = object_to_table(obj.position.x, obj.position.y, obj.shape)
            fx, fy = case.footprint_centre[body]
            errors.append((math.hypot(x - fx, y - fy), case.task, case.seed, obj.shape))
    assert len(errors) > 100
    worst = max(errors)
    assert worst[0] < 0.01, worst


def test_the_height_matters_a_tall_block_maps_short_at_table_level() -> None:
    """Mapped at z = 0, a 7 cm block's centroid lands 3.5 cm beyond it (toward the robot): the reason for heights."""
    task = get_task("visual_manipulation")
    with task.build(task.sample(0, "L1")) as episode:
        from nlap_local.sim.types import BodyPose

        body = episode.world.spawn("block", "red", BodyPose.planar(0.5, 0.3, 0.035)).body_id
        mask = mask_of(episode.render_views()["front"].segm, body)
    assert mask is not None
    x0, _ = object_to_table(mask.position.x, mask.position.y, None)
    xh, yh = object_to_table(mask.position.x, mask.position.y, "block")
    assert abs((0.5 - x0) - 0.035) < 0.003
    assert math.hypot(xh - 0.5, yh - 0.3) < 0.003


def test_same_seed_same_text_and_a_fresh_build_agrees(cases: list[Case]) -> None:
    for case in cases:
        assert case.again == case.description.to_text()
    for case in cases[:: len(cases) // 4]:
        task = get_task(case.task)
        with task.build(task.sample(case.seed, task.levels[0])) as episode:
            assert described(task, episode).to_text() == case.description.to_text()


def test_scene_listing_is_shuffled_by_the_episode_seed(cases: list[Case]) -> None:
    """Listing order must not follow body order (which is spawn order: the target first)."""
    orders = [[c.description.id_to_segm[i] for i in c.description.scene_ids] for c in cases
              if len(c.description.scene_ids) >= 3]
    assert any(order != sorted(order) for order in orders)
    assert sum(order == sorted(order) for order in orders) < len(orders) / 2
    a, b = listing_rng(7).permutation(10), listing_rng(7).permutation(10)
    assert (a == b).all() and not (listing_rng(8).permutation(10) == a).all()


def test_rotation_only_where_it_matters_and_twist_angles_read_off_the_frames(cases: list[Case]) -> None:
    for case in cases:
        scene_objects = [o for image in case.description.prompt_images if image.kind == "scene" for o in image.objects]
        scene_objects += case.description.environment.objects
        has = {o.rotation is not None for o in scene_objects}
        assert has == ({True} if case.task in ("rotate", "twist") else {False}), case.task
        if case.task == "twist":
            images = {image.name: image.objects[0] for image in case.description.prompt_images}
            angle = round(math.degrees(float(case.spec.param("angle"))))  # type: ignore[arg-type]
            for i in (1, 2, 3):
                before, after = images[f"before_twist_{i}"], images[f"after_twist_{i}"]
                assert before.rotation is not None and after.rotation is not None
                assert min((after.rotation - before.rotation - angle) % 360,
                           (angle - after.rotation + before.rotation) % 360) <= 1


def _flat(key: str) -> ObjectSpec:
    return ObjectSpec(key, "block", "red", TablePose(0.5, 0.0), (0.07, 0.07, 0.07))


def test_describe_image_measures_masks_and_leaves_out_what_it_cannot_see() -> None:
    segm = np.full((128, 256), 255, dtype=np.uint8)
    segm[10:12, 20:23] = 5  # 2 rows x 3 cols
    ids = Numbering(next_id=4)
    image = describe_image("environment", "scene", segm, [Subject(5, _flat("a")), Subject(6, _flat("hidden"))], ids,
                           rng=np.random.default_rng(0), scene_bodies=True)
    assert len(image.objects) == 1
    obj = image.objects[0]
    assert obj.id == 4 and ids.id_to_segm == {4: 5} and ids.id_to_key == {4: "a"} and ids.next_id == 5
    assert obj.size is not None and (obj.size.width, obj.size.height) == (24, 16)
    assert obj.position is not None and (obj.position.x, obj.position.y) == (8 * 21 + 4, 1024 - 8 * 10.5 - 4)


@pytest.mark.parametrize("option", [{"rotation": True}, {"rotation": "false"}])
def test_rotation_option_overrides_the_task_default(option: dict[str, object]) -> None:
    task = get_task("visual_manipulation")
    with task.build(task.sample(0, "L1")) as episode:
        description = described(task, episode, **option)
    wanted = option["rotation"] is True
    assert all((o.rotation is not None) == wanted for o in description.environment.objects)


def test_object_image_sizes_show_the_novel_height_adjective() -> None:
    """novel_adj can define its word as taller/shorter: only the object images' sizes can tell."""
    task = get_task("novel_adj")
    for seed in range(12):
        spec = task.sample(seed, "L1")
        pairs = [(spec.prompt.asset(f"demo_blicker_obj_{i}"), spec.prompt.asset(f"demo_less_blicker_obj_{i}"))
                 for i in (1, 2, 3)]
        if pairs[0][0].objects[0].scale == pairs[0][1].objects[0].scale:
            continue  # a lighter/darker episode
        with task.build(spec) as episode:
            images = {image.name: image.objects[0] for image in described(task, episode).prompt_images}
        for more, less in pairs:
            a, b = images[more.name].size, images[less.name].size
            assert a is not None and b is not None
            taller = more.objects[0].scale[2] > less.objects[0].scale[2]
            assert (a.height > b.height) == taller and a.width == b.width
        return
    pytest.fail("no height-defined novel_adj episode in 12 seeds")
