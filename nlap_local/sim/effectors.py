"""The two action primitives with a floating, invisible end effector: suction pick-and-place and spatula push."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from nlap_local.sim.bullet import pb
from nlap_local.sim.spatula import (
    BLADE_CLEARANCE,
    BLADE_HALF,
    FREE_SPEED,
    PUSH_END_OFFSET,
    PUSH_HEIGHT,
    PUSH_REST_HEIGHT,
    PUSH_SPEED,
    PUSH_START_OFFSET,
    SPATULA_PARK,
)
from nlap_local.sim.types import BodyPose, Escape, SimError, yaw_quaternion
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW

if TYPE_CHECKING:
    from nlap_local.sim.world import Observer, World

PICK_HEIGHT = 0.32  # spec 1.6
CONTACT_DISTANCE = 1e-3  # "touching" for the descent: within 1 mm (the original descends in 1 mm steps)
MIN_DESCENT_STEP = 1e-3
MAX_DESCENT_ITERATIONS = 400  # 0.32 m in 1 mm steps, plus slack
DROP_TOLERANCE = 0.02  # a placed object that slides further than this after release counts as dropped


@dataclass(frozen=True)
class PrimitiveResult:
    """What a primitive did. `status` is one of:

    * "placed" - picked, carried and released at first contact (suction);
    * "pushed" - the spatula swept the commanded segment;
    * "nothing_picked" - the probe landed on the table or plane (an empty spot or a hole in a shape);
    * "fixed_object" - the probe landed on a fixed base, which suction can never grasp;
    * "dropped" - the placed object slid or fell more than 2 cm after release;
    * "out_of_bounds" - a commanded point lies outside the action box; nothing moved.
    """

    status: str
    body_id: int | None = None
    touched_id: int | None = None
    steps: int = 0
    settled: bool = True
    escaped: tuple[Escape, ...] = ()
    message: str = ""

    @property
    def moved_something(self) -> bool:
        return self.status in ("placed", "pushed", "dropped")


def in_action_bounds(xy: Sequence[float], eps: float = 1e-9) -> bool:
    """Whether a planar point lies inside the action box of spec 1.4."""
    return all(lo - eps <= v <= hi + eps for v, lo, hi in zip(xy, ACTION_LOW, ACTION_HIGH, strict=True))


def _bounds_failure(points: Sequence[Sequence[float]]) -> PrimitiveResult | None:
    for p in points:
        if not in_action_bounds(p):
            return PrimitiveResult("out_of_bounds", message=f"point ({p[0]:.3f}, {p[1]:.3f}) is outside the "
                                   f"action box x {ACTION_LOW[0]}..{ACTION_HIGH[0]}, y {ACTION_LOW[1]}..{ACTION_HIGH[1]}")
    return None


# -- suction -------------------------------------------------------------------------------------------
def probe(world: World, xy: Sequence[float]) -> tuple[int, float]:
    """The body a point probe descending at (x, y) touches first, and the contact height (-1 if none)."""
    start, end = (xy[0], xy[1], PICK_HEIGHT), (xy[0], xy[1], -0.05)
    hit = pb.rayTest(start, end, physicsClientId=world.client)[0]
    return int(hit[0]), float(hit[3][2])


def _candidates(world: World, held: int) -> list[int]:
    """Bodies the held object could meet while descending: those overlapping it in x, y."""
    lo, hi = pb.getAABB(held, physicsClientId=world.client)
    skip = {held, *world.robot_ids}
    out = []
    for body in range(pb.getNumBodies(physicsClientId=world.client)):
        bid = pb.getBodyUniqueId(body, physicsClientId=world.client)
        if bid in skip:
            continue
        olo, ohi = pb.getAABB(bid, physicsClientId=world.client)
        if olo[0] <= hi[0] and ohi[0] >= lo[0] and olo[1] <= hi[1] and ohi[1] >= lo[1]:
            out.append(bid)
    return out


def _clearance(world: World, held: int, others: Sequence[int], reach: float) -> float:
    best = reach
    for other in others:
        for point in pb.getClosestPoints(held, other, reach, physicsClientId=world.client):
            best = min(best, point[8])
    return best


def _descend(world: World, held: int, tip_xy: Sequence[float], tip_yaw: float,
             rel: tuple[Sequence[float], Sequence[float]]) -> BodyPose:
    """Lower the held object from the carry height until it touches anything; returns its pose there.

    Conservative advancement: a pure translation by less than the current clearance cannot collide, so
    the object drops by (clearance - margin) at a time, and by 1 mm when something is laterally close.
    """
    others = None
    z = PICK_HEIGHT
    pose = None
    for _ in range(MAX_DESCENT_ITERATIONS):
        pos, orn = pb.multiplyTransforms((tip_xy[0], tip_xy[1], z), yaw_quaternion(tip_yaw), rel[0], rel[1])
        pose = BodyPose((pos[0], pos[1], pos[2]), (orn[0], orn[1], orn[2], orn[3]))
        world.set_pose(held, pose)
        if others is None:
            others = _candidates(world, held)
        gap = _clearance(world, held, others, reach=0.4)
        if gap <= CONTACT_DISTANCE:
            return pose
        z -= max(gap - 0.5 * CONTACT_DISTANCE, MIN_DESCENT_STEP)
    raise SimError(f"The held object {held} found nothing to land on below ({tip_xy[0]:.3f}, {tip_xy[1]:.3f}).")


def pick_and_place(world: World, pick: Sequence[float], place: Sequence[float], *, pick_yaw: float = 0.0,
                   place_yaw: float = 0.0, settle_steps: int | None = None) -> PrimitiveResult:
    """Suction pick-and-place (spec 1.6) from planar points; the object turns by place_yaw - pick_yaw.

    The probe descends at `pick` to the first surface; a free task object there is welded rigidly (its pose
    relative to the tool is kept), lifted to 0.32 m, carried to `place` with the tool turned to `place_yaw`,
    lowered until it first touches anything, released and left to settle.
    """
    failure = _bounds_failure([pick, place])
    if failure:
        return failure
    touched, z_hit = probe(world, pick)
    obj = next((o for o in world.objects if o.body_id == touched), None)
    if obj is None:
        return PrimitiveResult("nothing_picked", touched_id=touched if touched >= 0 else None,
                               message=f"nothing to pick at ({pick[0]:.3f}, {pick[1]:.3f})")
    if obj.fixed:
        return PrimitiveResult("fixed_object", touched_id=touched,
                               message=f"the {obj.shape} (body {touched}) is fixed and cannot be picked")
    start = world.pose(touched)
    tip_inv = pb.invertTransform((pick[0], pick[1], z_hit), yaw_quaternion(pick_yaw))
    rel = pb.multiplyTransforms(tip_inv[0], tip_inv[1], start.position, start.orientation)
    released = _descend(world, touched, place, place_yaw, rel)
    report = world.settle(settle_steps)
    final = world.pose(touched)
    slid = math.dist(final.xy, released.xy) > DROP_TOLERANCE or released.position[2] - final.position[2] > DROP_TOLERANCE
    escaped = world.escaped()
    status = "dropped" if slid or any(e.body_id == touched for e in escaped) else "placed"
    return PrimitiveResult(status, body_id=touched, touched_id=touched, steps=report.steps, settled=report.settled,
                           escaped=escaped, message=f"{obj.shape} (body {touched}) {status}")


# -- spatula -------------------------------------------------------------------------------------------
def _move_blade(client: int, blade: int, point: Sequence[float] | np.ndarray, orn: Sequence[float],
                velocity: Sequence[float] | np.ndarray) -> None:
    cid = pb.getConstraintUniqueId(0, physicsClientId=client)
    pb.changeConstraint(cid, list(point), jointChildFrameOrientation=list(orn), maxForce=1e4, physicsClientId=client)
    pb.resetBasePositionAndOrientation(blade, list(point), list(orn), physicsClientId=client)
    pb.resetBaseVelocity(blade, list(velocity), (0, 0, 0), physicsClientId=client)


def _blade_path(start: np.ndarray, end: np.ndarray) -> list[np.ndarray]:
    """Blade-centre waypoints: down at start, along to end at the push height, back up."""
    low = PUSH_HEIGHT - BLADE_CLEARANCE + BLADE_HALF[2]
    high = PUSH_REST_HEIGHT - BLADE_CLEARANCE + BLADE_HALF[2]

    def segment(a: np.ndarray, b: np.ndarray, speed: float) -> list[np.ndarray]:
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / speed))
        return [a + (b - a) * (k / n) for k in range(1, n + 1)]

    a, b = np.array([*start, high]), np.array([*start, low])
    c, d = np.array([*end, low]), np.array([*end, high])
    return [a, *segment(a, b, FREE_SPEED), *segment(b, c, PUSH_SPEED), *segment(c, d, FREE_SPEED)]


def push(world: World, start: Sequence[float], end: Sequence[float], *,
         settle_steps: int | None = None, observer: Observer | None = None) -> PrimitiveResult:
    """Spatula sweep (spec 1.7) as a straight Cartesian push (quirk 3's accepted improvement).

    The blade, perpendicular to the push, starts 2 cm behind `start`, moves at the push height and stops
    5 cm short of `end`, then rises; pushed objects are moved by contact only. An `observer` sees the
    world every few physics steps of the push and of the settle that follows.
    """
    if world.spatula_id is None:
        raise SimError("This world has no spatula; create it with WorldConfig(end_effector='spatula').")
    failure = _bounds_failure([start, end])
    if failure:
        return failure
    s, e = np.asarray(start[:2], float), np.asarray(end[:2], float)
    length = float(np.linalg.norm(e - s))
    if length < 1e-6:
        return PrimitiveResult("pushed", message="zero-length push: nothing moved")
    d = (e - s) / length
    orn = yaw_quaternion(math.atan2(d[1], d[0]))
    blade, dt = world.spatula_id, world.config.time_step
    path = _blade_path(s - PUSH_START_OFFSET * d, e - PUSH_END_OFFSET * d)
    prev = path[0]
    for k, point in enumerate(path, start=1):
        # The blade also gets its path velocity, so contacts push objects along instead of kicking them.
        _move_blade(world.client, blade, point, orn, (point - prev) / dt)
        pb.stepSimulation(physicsClientId=world.client)
        if observer is not None and k % observer.every == 0:
            observer.callback(k)
        prev = point
    _move_blade(world.client, blade, SPATULA_PARK, (0, 0, 0, 1), (0, 0, 0))
    report = world.settle(settle_steps, observer=observer)
    return PrimitiveResult("pushed", steps=len(path) + report.steps, settled=report.settled,
                           escaped=world.escaped(), message=f"pushed {length:.3f} m")
