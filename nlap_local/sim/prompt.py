"""Prompt images (spec 2.5): one object alone on white, or a whole scene drawn exactly at given poses."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType

from nlap_local.env.view import VIEWS, CameraImage
from nlap_local.sim.types import BodyPose, ObjectSpawn
from nlap_local.sim.world import World, WorldConfig

OBJECT_POSE = BodyPose.planar(0.5, 0.0, 0.0, math.pi / 2)  # spec 2.5: letters then read upright in the top view
_OBJECT_WORLD = WorldConfig(end_effector=None, plane=False, table=False)
_SCENE_WORLD = WorldConfig(end_effector=None)


@dataclass(frozen=True)
class ObjInfo:
    """Who is who in a prompt image's segmentation."""

    obj_id: int
    obj_name: str
    obj_color: str


@dataclass(frozen=True, eq=False)
class PromptImage:
    """Both views of one placeholder: `placeholder_type` is "object" or "scene"."""

    placeholder_type: str
    images: dict[str, CameraImage]
    obj_info: tuple[ObjInfo, ...]


class PromptRenderer:
    """Renders prompt images in a private world that is wiped for every image, reused because starting a
    PyBullet client costs tens of milliseconds. Close it (or use `with`) when done."""

    def __init__(self) -> None:
        self._world = World(_OBJECT_WORLD)

    def object_image(self, shape: str, texture: str, *, size: Sequence[float] | None = None,
                     scale: float | Sequence[float] = 1.0) -> PromptImage:
        """The object alone (no plane, no table) at (0.5, 0, 0), yaw pi/2, on white; its id is 0."""
        self._world.reset(_OBJECT_WORLD)
        obj = self._world.spawn(shape, texture, OBJECT_POSE, size=size, scale=scale)
        images = self._world.render_views(VIEWS)
        return PromptImage("object", images, (ObjInfo(obj.body_id, shape, texture),))

    def scene_image(self, spawns: Sequence[ObjectSpawn]) -> PromptImage:
        """Plane (id 0), table (id 1), then the objects (ids 2, 3, ...) at exactly their poses, unsimulated."""
        self._world.reset(_SCENE_WORLD)
        objs = self._world.spawn_all(spawns)
        images = self._world.render_views(VIEWS)
        return PromptImage("scene", images, tuple(ObjInfo(o.body_id, o.shape, o.texture) for o in objs))

    def close(self) -> None:
        self._world.close()

    def __enter__(self) -> PromptRenderer:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
