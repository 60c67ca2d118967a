"""The camera model agrees with PyBullet's matrices, the spec's image geometry and the rendered pixels."""

from __future__ import annotations

import numpy as np
import pytest

from nlap_local.sim.bullet import pb
from nlap_local.sim.camera import CAMERAS, FRONT, TOP
from nlap_local.sim.types import BodyPose
from nlap_local.sim.world import World


@pytest.mark.parametrize("name", ["front", "top"])
def test_matrices_match_pybullet(name: str) -> None:
    cam = CAMERAS[name]
    q = pb.getQuaternionFromEuler(cam.euler)
    rot = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)
    np.testing.assert_allclose(cam.rotation, rot, atol=1e-9)
    view = pb.computeViewMatrix(cam.position, np.asarray(cam.position) + rot @ [0, 0, 1], rot @ [0, -1, 0])
    np.testing.assert_allclose(cam.view_matrix(), view, atol=1e-4)
    proj = pb.computeProjectionMatrixFOV(cam.fov_y_deg, 2.0, cam.near, cam.far)
    np.testing.assert_allclose(cam.projection_matrix(), proj, rtol=1e-5)


def test_round_trip_on_the_table_within_2mm() -> None:
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0.25, 0.75, 200), rng.uniform(-0.5, 0.5, 200), np.zeros(200)])
    for cam in (FRONT, TOP):
        back = cam.pixel_to_plane(cam.project(pts), z=0.0)
        assert np.abs(back - pts).max() < 0.002
        # and from rounded (integer) pixels, the error is the pixel size, about 4 mm
        coarse = cam.pixel_to_plane(np.round(cam.project(pts)), z=0.0)
        assert np.abs(coarse - pts)[:, :2].max() < 0.0045


def test_image_geometry_of_the_spec() -> None:
    """Spec 2.1: top row = 64 + (x - 0.5)/0.0039844, col = 128 + y/0.0039844; front maps x, z as 177.8 rows/m."""
    pts = np.array([[0.3, -0.4, 0.0], [0.7, 0.3, 0.0], [0.5, 0.0, 0.0]])
    top = TOP.project(pts)
    np.testing.assert_allclose(top[:, 1], 128 + pts[:, 1] / 0.0039844, atol=0.1)
    np.testing.assert_allclose(top[:, 0], 63 + (pts[:, 0] - 0.5) / 0.0039844, atol=0.1)
    front = FRONT.project(np.array([[0.41, 0.0, 0.0], [0.75, 0.0, 0.0], [0.41, 0.0, 0.1]]))
    np.testing.assert_allclose(front[:, 0], [63, 63 + 177.8 * 0.34, 63 - 17.78], atol=0.3)
    assert TOP.project(np.array([[0.25, 0, 0]]))[0, 0] < FRONT.project(np.array([[0.75, 0, 0]]))[0, 0]


def test_rendered_centroids_match_the_model(world: World) -> None:
    """A tiny cube's segmentation centroid lands on its projected centre within a pixel, in both views."""
    world.reset()
    spots = [(0.3, -0.35), (0.5, 0.0), (0.68, 0.4)]
    objs = [world.spawn("small block", "red", BodyPose.planar(x, y, 0.015), scale=0.5) for x, y in spots]
    images = world.render_views()
    for name, image in images.items():
        for obj, (x, y) in zip(objs, spots, strict=True):
            rows, cols = np.nonzero(image.segm == obj.body_id)
            assert len(rows) > 0
            want = CAMERAS[name].project(np.array([[x, y, 0.015]]))[0]  # a cube's silhouette centres on its centre
            assert abs(rows.mean() - want[0]) < 1.0 and abs(cols.mean() - want[1]) < 1.0
