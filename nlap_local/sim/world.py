"""The tabletop world: one PyBullet DIRECT client, plane + table, spawning, queries, settling and rendering."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from nlap_local.env.view import VIEWS, CameraImage
from nlap_local.sim import bodies, placement
from nlap_local.sim.bullet import pb
from nlap_local.sim.camera import CAMERAS, CameraModel
from nlap_local.sim.geometry import Geometry
from nlap_local.sim.shapes import shape_geometry
from nlap_local.sim.textures import texture_path
from nlap_local.sim.types import (
    BodyPose,
    Escape,
    ObjectSpawn,
    SettleBudgetError,
    SettleReport,
    SimError,
    SimObject,
)
from nlap_local.sim.vocab import SHAPES, WORKSPACE_HIGH, WORKSPACE_LOW, texture_info

PLANE_TOP = -0.001  # spec 1.2: objects rest on the plane, whose top is 1 mm below z = 0
PLANE_RGBA = (1.0, 1.0, 1.0, 1.0)  # TinyRenderer's default light draws this as ~239 grey, as in VIMA-Bench
TABLE_RGBA = (0.2, 0.2, 0.2, 1.0)
FELL_Z = -0.05


@dataclass(frozen=True)
class Observer:
    """A callback run every `every` physics steps inside a primitive or a settle loop, with the step count
    (the original checks sweep constraints every 50 step-counter ticks, about 25 physics steps)."""

    callback: Callable[[int], object]
    every: int = 25


@dataclass(frozen=True)
class WorldConfig:
    """Physics and scene settings (spec 1.3). `end_effector` reserves body ids 2-4 the way the original's
    arm and tools do, so task objects get the same ids (from 5 with suction, from 4 with the spatula)."""

    end_effector: str | None = "suction"  # "suction", "spatula" or None (prompt images)
    plane: bool = True
    table: bool = True
    time_step: float = 1.0 / 240.0
    gravity: float = -9.8
    settle_speed: float = 5e-3
    settle_max_steps: int = 1000


def _scale3(scale: float | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(scale, int | float):
        return (float(scale),) * 3
    sx, sy, sz = (float(v) for v in scale)
    return (sx, sy, sz)


class World:
    """A PyBullet world of its own (never the module-global client). Use as a context manager or close()."""

    def __init__(self, config: WorldConfig | None = None) -> None:
        self.config = config or WorldConfig()
        self.client = pb.connect(pb.DIRECT)
        if self.client < 0:
            raise SimError("PyBullet could not start a DIRECT physics client.")
        self._objects: dict[int, SimObject] = {}
        self._textures: dict[str, int] = {}
        self.plane_id: int | None = None
        self.table_id: int | None = None
        self.robot_ids: tuple[int, ...] = ()
        self.spatula_id: int | None = None
        self.reset()

    # -- lifecycle -----------------------------------------------------------------------------------
    def reset(self, config: WorldConfig | None = None) -> None:
        """Wipe the simulation and rebuild plane, table and end-effector placeholders in spec order."""
        if config is not None:
            self.config = config
        c, cfg = self.client, self.config
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, cfg.gravity, physicsClientId=c)
        pb.setTimeStep(cfg.time_step, physicsClientId=c)
        self._objects.clear()
        self._textures.clear()
        self.plane_id = self.table_id = self.spatula_id = None
        self.robot_ids = ()
        if cfg.plane:
            half = (5.0, 5.0, 0.5)
            self.plane_id = pb.createMultiBody(
                0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c),
                pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=PLANE_RGBA, physicsClientId=c),
                basePosition=(0, 0, PLANE_TOP - half[2]), physicsClientId=c)
        if cfg.table:
            half = (0.25, 0.5, 0.0001)
            self.table_id = pb.createMultiBody(
                0, -1, pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_RGBA, physicsClientId=c),
                basePosition=(0.5, 0, PLANE_TOP + half[2]), physicsClientId=c)
        if cfg.end_effector is not None:
            self._add_effector_bodies(cfg.end_effector)

    def _add_effector_bodies(self, kind: str) -> None:
        c = self.client
        arm = pb.createMultiBody(0, -1, -1, basePosition=(0, 0, 0), physicsClientId=c)
        if kind == "suction":
            base = pb.createMultiBody(0, -1, -1, basePosition=(0, 0, 0), physicsClientId=c)
            tip = pb.createMultiBody(0, -1, -1, basePosition=(0, 0, 0), physicsClientId=c)
            self.robot_ids = (arm, base, tip)
        elif kind == "spatula":
            self.spatula_id = bodies.create_spatula(c)
            self.robot_ids = (arm, self.spatula_id)
        else:
            raise SimError(f"Unknown end effector {kind!r}; use 'suction' or 'spatula'.")

    def close(self) -> None:
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __del__(self) -> None:
        # A forgotten close() must not leak a physics client; at interpreter exit pybullet may be gone.
        with contextlib.suppress(Exception):
            self.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- objects -------------------------------------------------------------------------------------
    def spawn(self, shape: str, texture: str, pose: BodyPose, *, size: Sequence[float] | None = None,
              scale: float | Sequence[float] = 1.0, fixed: bool | None = None) -> SimObject:
        """Add a task object. `size` sets boxes', containers' and props' geometry (default: nominal);
        `scale` stretches any shape; `fixed` overrides the spec's fixed/free role."""
        if shape not in SHAPES:
            raise SimError(f"Unknown shape {shape!r}.", hint=f"Known shapes: {', '.join(SHAPES)}.")
        try:
            tex = texture_info(texture)
        except KeyError:
            raise SimError(f"Unknown texture {texture!r}.", hint="See nlap_local.sim.vocab.TEXTURES.") from None
        info = SHAPES[shape]
        size3 = tuple(float(v) for v in (size or info.nominal_size))
        scale3 = _scale3(scale)
        is_fixed = info.fixed if fixed is None else fixed
        geometry = shape_geometry(shape, (size3[0], size3[1], size3[2]), scale3, is_fixed)
        body = bodies.create_body(self.client, geometry, mass=0.0 if is_fixed else info.mass,
                                  position=pose.position, orientation=pose.orientation, rgba=tex.rgba)
        if not is_fixed:
            bodies.set_dynamics(self.client, body, friction=info.friction)
        elif geometry.collision_groups:
            pb.changeDynamics(body, -1, lateralFriction=info.friction, physicsClientId=self.client)
        if tex.kind == "image":
            pb.changeVisualShape(body, -1, textureUniqueId=self._texture_id(texture), physicsClientId=self.client)
        obj = SimObject(body, shape, texture, (size3[0], size3[1], size3[2]), scale3, is_fixed)
        self._objects[body] = obj
        return obj

    def spawn_all(self, spawns: Iterable[ObjectSpawn]) -> list[SimObject]:
        """Spawn several objects in order (ids follow the order)."""
        return [self.spawn(s.shape, s.texture, s.pose, size=s.size, scale=s.scale) for s in spawns]

    def _texture_id(self, name: str) -> int:
        if name not in self._textures:
            self._textures[name] = pb.loadTexture(str(texture_path(name)), physicsClientId=self.client)
        return self._textures[name]

    def remove(self, body_id: int) -> None:
        self._object(body_id)
        pb.removeBody(body_id, physicsClientId=self.client)
        del self._objects[body_id]

    def _object(self, body_id: int) -> SimObject:
        if body_id not in self._objects:
            raise SimError(f"Body {body_id} is not a task object of this world.")
        return self._objects[body_id]

    @property
    def objects(self) -> tuple[SimObject, ...]:
        """Task objects in spawn order."""
        return tuple(self._objects.values())

    def object(self, body_id: int) -> SimObject:
        return self._object(body_id)

    def geometry(self, body_id: int) -> Geometry:
        """The body-frame geometry a task object was built from."""
        obj = self._object(body_id)
        return shape_geometry(obj.shape, obj.size, obj.scale, obj.fixed)

    # -- queries -------------------------------------------------------------------------------------
    def pose(self, body_id: int) -> BodyPose:
        pos, orn = pb.getBasePositionAndOrientation(body_id, physicsClientId=self.client)
        return BodyPose((pos[0], pos[1], pos[2]), (orn[0], orn[1], orn[2], orn[3]))

    def set_pose(self, body_id: int, pose: BodyPose) -> None:
        """Teleport a body and stop it."""
        pb.resetBasePositionAndOrientation(body_id, pose.position, pose.orientation, physicsClientId=self.client)
        pb.resetBaseVelocity(body_id, (0, 0, 0), (0, 0, 0), physicsClientId=self.client)

    def aabb(self, body_id: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """World-frame axis-aligned box (min, max) of the body's visual geometry (props have no collision)."""
        geo = self.geometry(body_id) if body_id in self._objects else None
        if geo is None:
            lo, hi = pb.getAABB(body_id, physicsClientId=self.client)
            return (lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])
        pts = self._world_points(body_id, geo.vertices)
        lo3, hi3 = pts.min(axis=0), pts.max(axis=0)
        return (float(lo3[0]), float(lo3[1]), float(lo3[2])), (float(hi3[0]), float(hi3[1]), float(hi3[2]))

    def _world_points(self, body_id: int, local: np.ndarray) -> np.ndarray:
        pose = self.pose(body_id)
        rot = np.array(pb.getMatrixFromQuaternion(pose.orientation)).reshape(3, 3)
        return local @ rot.T + np.asarray(pose.position)

    def footprints(self, body_ids: Iterable[int] | None = None) -> list[np.ndarray]:
        """2-D convex polygons (world x, y) covered by the given task objects (default: all)."""
        out = []
        for bid in self._objects if body_ids is None else body_ids:
            for poly in self.geometry(bid).footprints:
                pts = self._world_points(bid, np.column_stack([poly, np.zeros(len(poly))]))
                out.append(pts[:, :2])
        return out

    def occupancy(self, body_ids: Iterable[int] | None = None) -> np.ndarray:
        """The (320, 160) heightmap-grid mask of cells covered by task objects (input of sample_placement)."""
        return placement.occupancy(self.footprints(body_ids))

    def escaped(self, body_ids: Iterable[int] | None = None) -> tuple[Escape, ...]:
        """Task objects whose origin left the valid workspace box (x, y) or fell below the table."""
        out = []
        for bid in self._objects if body_ids is None else body_ids:
            pos = self.pose(bid).position
            if pos[2] < FELL_Z:
                out.append(Escape(bid, "fell", pos))
            elif not (WORKSPACE_LOW[0] <= pos[0] <= WORKSPACE_HIGH[0] and WORKSPACE_LOW[1] <= pos[1] <= WORKSPACE_HIGH[1]):
                out.append(Escape(bid, "out_of_workspace", pos))
        return tuple(out)

    # -- physics -------------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)

    def free_ids(self) -> list[int]:
        return [b for b, o in self._objects.items() if not o.fixed]

    def settle(self, max_steps: int | None = None, *, strict: bool = False,
               observer: Observer | None = None) -> SettleReport:
        """Step until every free object moves slower than the spec's 5 mm/s, at most `max_steps` steps.

        Out of budget: the report says `settled=False` (the original warns and goes on), or with
        `strict=True` a SettleBudgetError names the bodies still moving. `observer` is called every
        `observer.every` steps (sweeps check their constraint while things still move).
        """
        budget = self.config.settle_max_steps if max_steps is None else max_steps
        ids = self.free_ids()
        moving: list[int] = []
        for steps in range(1, budget + 1):
            pb.stepSimulation(physicsClientId=self.client)
            if observer is not None and steps % observer.every == 0:
                observer.callback(steps)
            moving = [b for b in ids if np.linalg.norm(pb.getBaseVelocity(b, physicsClientId=self.client)[0])
                      >= self.config.settle_speed]
            if not moving:
                return SettleReport(steps, True)
        if strict:
            raise SettleBudgetError(f"Objects {moving} were still moving after {budget} physics steps.",
                                    hint="Raise the step budget or check for objects spawned inside each other.")
        return SettleReport(budget, False, tuple(moving or ids))

    # -- rendering -----------------------------------------------------------------------------------
    def render(self, view: str | CameraModel) -> CameraImage:
        """RGB + exact segmentation (uint8 body ids, 255 = nothing) of one camera."""
        cam = CAMERAS[view] if isinstance(view, str) else view
        _, _, rgba, _, seg = pb.getCameraImage(
            cam.width, cam.height, cam.view_matrix(), cam.projection_matrix(), renderer=pb.ER_TINY_RENDERER,
            physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3].copy()
        segm = np.asarray(seg, dtype=np.int64).reshape(cam.height, cam.width).astype(np.uint8)
        return CameraImage(cam.name, rgb, segm)

    def render_views(self, views: Sequence[str] = VIEWS) -> dict[str, CameraImage]:
        return {v: self.render(v) for v in views}
