"""The front and top agent cameras of spec 2.1 as a pure-numpy pinhole model (pixels <-> table plane)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nlap_local.env.view import FRONT_VIEW, TOP_VIEW

IMAGE_HEIGHT = 128
IMAGE_WIDTH = 256


def euler_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation of PyBullet's getQuaternionFromEuler(roll, pitch, yaw): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class CameraModel:
    """A camera as the spec places it. Pixel coordinates are (row, col) floats; integer (r, c) is where
    TinyRenderer samples pixel r, c (measured: the optical axis falls on row H/2 - 1, col W/2).

    `intrinsics` is the OpenCV-style K (x right, y down); `world_to_camera` the 4 x 4 extrinsics.
    """

    name: str
    position: tuple[float, float, float]
    euler: tuple[float, float, float]
    fx: float
    near: float
    far: float
    height: int = IMAGE_HEIGHT
    width: int = IMAGE_WIDTH

    @property
    def rotation(self) -> np.ndarray:
        return euler_to_matrix(*self.euler)

    @property
    def forward(self) -> np.ndarray:
        return self.rotation @ np.array([0.0, 0.0, 1.0])

    @property
    def up(self) -> np.ndarray:
        """Image-up in the world (spec: R * (0, -1, 0))."""
        return self.rotation @ np.array([0.0, -1.0, 0.0])

    @property
    def right(self) -> np.ndarray:
        return np.cross(self.forward, self.up)

    @property
    def fov_y_deg(self) -> float:
        return math.degrees(2 * math.atan((self.height / 2) / self.fx))

    @property
    def intrinsics(self) -> np.ndarray:
        """K with fx = fy (square pixels), principal point at (col W/2, row H/2 - 1)."""
        return np.array([[self.fx, 0.0, self.width / 2], [0.0, self.fx, self.height / 2 - 1], [0.0, 0.0, 1.0]])

    @property
    def world_to_camera(self) -> np.ndarray:
        """4 x 4 extrinsics into OpenCV camera axes (x = image right, y = image down, z = forward)."""
        rot = np.stack([self.right, -self.up, self.forward])
        out = np.eye(4)
        out[:3, :3] = rot
        out[:3, 3] = -rot @ np.asarray(self.position)
        return out

    def view_matrix(self) -> list[float]:
        """The OpenGL view matrix (column-major, as PyBullet's computeViewMatrix returns it)."""
        f, u = self.forward / np.linalg.norm(self.forward), self.up
        s = np.cross(f, u)
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        eye = np.asarray(self.position)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = [-s @ eye, -u @ eye, f @ eye]
        return [float(v) for v in m.T.reshape(-1)]

    def projection_matrix(self) -> list[float]:
        """The OpenGL projection (column-major), as computeProjectionMatrixFOV(fov, W/H, near, far)."""
        t = 1.0 / math.tan(math.radians(self.fov_y_deg) / 2)
        aspect = self.width / self.height
        n, f = self.near, self.far
        m = np.array([[t / aspect, 0, 0, 0], [0, t, 0, 0], [0, 0, (f + n) / (n - f), 2 * f * n / (n - f)],
                      [0, 0, -1, 0]])
        return [float(v) for v in m.T.reshape(-1)]

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> pixel coordinates (N, 2) as (row, col) floats."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        cam = (self.world_to_camera[:3, :3] @ pts.T).T + self.world_to_camera[:3, 3]
        uvw = (self.intrinsics @ cam.T).T
        return np.column_stack([uvw[:, 1] / uvw[:, 2], uvw[:, 0] / uvw[:, 2]])

    def rays(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) as (row, col) -> (origins, unit directions) in the world."""
        px = np.atleast_2d(np.asarray(pixels, dtype=float))
        k_inv = np.linalg.inv(self.intrinsics)
        dirs_cam = (k_inv @ np.column_stack([px[:, 1], px[:, 0], np.ones(len(px))]).T).T
        dirs = (self.world_to_camera[:3, :3].T @ dirs_cam.T).T
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        return np.broadcast_to(np.asarray(self.position, dtype=float), dirs.shape), dirs

    def pixel_to_plane(self, pixels: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Pixel coordinates (N, 2) -> the world points (N, 3) where their rays meet the plane at height z."""
        origins, dirs = self.rays(pixels)
        t = (z - origins[:, 2]) / dirs[:, 2]
        return origins + dirs * t[:, None]


FRONT = CameraModel(FRONT_VIEW, (1000.0 + 0.5 - 0.09, 0.0, 1000.0), (math.pi / 4, math.pi, -math.pi / 2),
                    64e4 // 1.80, 900.0, 10001.0)
TOP = CameraModel(TOP_VIEW, (0.5, 0.0, 1000.0), (0.0, math.pi, -math.pi / 2), 64e4 // 2.55, 900.0, 1001.0)
CAMERAS: dict[str, CameraModel] = {FRONT_VIEW: FRONT, TOP_VIEW: TOP}
