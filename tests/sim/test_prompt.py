"""Prompt images: an object alone on white with id 0, a scene with plane, table and objects from id 2."""

from __future__ import annotations

import math

import numpy as np

from nlap_local.sim.prompt import PromptRenderer
from nlap_local.sim.types import BodyPose, ObjectSpawn


def test_object_image_is_the_object_alone_on_white() -> None:
    with PromptRenderer() as pr:
        image = pr.object_image("letter A", "red")
        tiny = pr.object_image("small block", "red", scale=7)
        small = pr.object_image("small block", "red")
    assert image.placeholder_type == "object"
    assert [(i.obj_id, i.obj_name, i.obj_color) for i in image.obj_info] == [(0, "letter A", "red")]
    for view in ("front", "top"):
        im = image.images[view]
        assert set(np.unique(im.segm).tolist()) == {0, 255}
        background = im.rgb[im.segm == 255]
        assert (background == 255).all()
        rows, cols = np.nonzero(im.segm == 0)
        assert abs(cols.mean() - 128) < 3  # centred on (0.5, 0)
    top = image.images["top"].segm == 0
    rows, cols = np.nonzero(top)
    # yaw pi/2 turns the letter upright: taller (rows) than wide... of the 0.09 x 0.103 letter
    assert (rows.max() - rows.min()) > (cols.max() - cols.min())
    assert (tiny.images["top"].segm == 0).sum() > 30 * (small.images["top"].segm == 0).sum()


def test_scene_image_draws_objects_exactly_at_their_poses() -> None:
    spawns = [ObjectSpawn("block", "red", BodyPose.planar(0.4, -0.2, 0.2)),  # floating: scenes are not simulated
              ObjectSpawn("bowl", "blue", BodyPose.planar(0.6, 0.25, 0.0, math.pi / 3))]
    with PromptRenderer() as pr:
        scene = pr.scene_image(spawns)
    assert scene.placeholder_type == "scene"
    assert [i.obj_id for i in scene.obj_info] == [2, 3]
    top = scene.images["top"].segm
    assert {0, 1, 2, 3} <= set(np.unique(top).tolist())
    rows, cols = np.nonzero(top == 2)
    assert abs(rows.mean() - (63 + (0.4 - 0.5) / 0.0039844)) < 1.5
    assert abs(cols.mean() - (128 - 0.2 / 0.0039844)) < 1.5
