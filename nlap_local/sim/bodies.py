"""Turning a Geometry into PyBullet shapes: visual meshes from arrays, collision hulls from cached OBJ files."""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any

from nlap_local.core.paths import cache_writes, nlap_home
from nlap_local.sim.bullet import pb
from nlap_local.sim.geometry import Geometry
from nlap_local.sim.spatula import BLADE_HALF, SPATULA_MASS, SPATULA_PARK

MESH_VERSION = "v1"


def mesh_dir() -> Path:
    """Where generated collision OBJ files are cached (content-addressed, so they never go stale)."""
    return nlap_home() / "sim" / f"meshes-{MESH_VERSION}"


def _obj_text(geometry: Geometry) -> str:
    # One `o` group per collision group: PyBullet collides a free body as the convex hull of each group's
    # vertices (a compound when there are several). Free objects are one group, as in the original, whose
    # single-mesh URDFs collide as one hull; fixed bases are a group per piece, so bowls stay concave.
    lines: list[str] = []
    base = 1
    for k, group in enumerate(geometry.collision_groups):
        lines.append(f"o group{k}")
        for piece in group:
            points = piece.points()
            lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points]
            n = len(points) // 2
            lines += [f"f {base + i} {base + (i + 1) % n} {base + n + (i + 1) % n} {base + n + i}" for i in range(n)]
            lines.append("f " + " ".join(str(base + i) for i in range(n)))
            lines.append("f " + " ".join(str(base + n + i) for i in range(n)))
            base += len(points)
    return "\n".join(lines) + "\n"


@lru_cache(maxsize=512)
def _obj_file(geometry: Geometry) -> tuple[str, str]:
    text = _obj_text(geometry)
    return hashlib.sha256(text.encode()).hexdigest()[:20], text


def collision_file(geometry: Geometry) -> str:
    """The OBJ file holding a geometry's collision groups, written once (atomically) into the cache; checked on
    every call so a cache folder that was cleared (or a changed $NLAP_HOME) is simply refilled."""
    digest, text = _obj_file(geometry)
    path = mesh_dir() / f"{digest}.obj"
    if not path.exists():
        with cache_writes("a collision mesh"):
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".obj.tmp")
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            os.replace(tmp, path)
    return str(path)


@lru_cache(maxsize=512)
def _visual_lists(geometry: Geometry) -> dict[str, list[Any]]:
    return {"vertices": geometry.vertices.tolist(), "indices": geometry.indices.tolist(),
            "uvs": geometry.uvs.tolist(), "normals": geometry.normals.tolist()}


def create_body(client: int, geometry: Geometry, *, mass: float, position: tuple[float, float, float],
                orientation: tuple[float, float, float, float], rgba: tuple[float, float, float, float]) -> int:
    """A single-link body: visual mesh, collision hull or compound (or none), inertial frame at the body origin.

    Keeping the inertial frame at the origin matters: PyBullet reports base poses of the inertial frame,
    and the origin is the success reference point of every shape.
    """
    visual = pb.createVisualShape(pb.GEOM_MESH, rgbaColor=rgba, physicsClientId=client, **_visual_lists(geometry))
    collision = -1
    if geometry.collision_groups:
        collision = pb.createCollisionShape(pb.GEOM_MESH, fileName=collision_file(geometry), physicsClientId=client)
    return pb.createMultiBody(baseMass=mass, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
                              basePosition=position, baseOrientation=orientation, physicsClientId=client)


def set_dynamics(client: int, body: int, *, friction: float, inertia_scale: float = 3.0) -> None:
    """Friction and rolling friction of spec 3.1; inertia scaled up as the original does, for calmer contacts."""
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    inertia = [v * inertia_scale for v in info[2]]
    pb.changeDynamics(body, -1, lateralFriction=friction, rollingFriction=1e-4, localInertiaDiagonal=inertia,
                      physicsClientId=client)


def create_spatula(client: int) -> int:
    """The spatula blade: a heavy free box with an invisible visual, parked out of every camera's view."""
    collision = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=BLADE_HALF, physicsClientId=client)
    visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=BLADE_HALF, rgbaColor=(0, 0, 0, 0), physicsClientId=client)
    body = pb.createMultiBody(SPATULA_MASS, collision, visual, basePosition=SPATULA_PARK, physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=0.5, physicsClientId=client)
    # A world-fixed constraint holds the blade against gravity; pushes move its pivot along the path.
    pb.createConstraint(body, -1, -1, -1, pb.JOINT_FIXED, (0, 0, 0), (0, 0, 0), SPATULA_PARK, physicsClientId=client)
    return body
