"""What the two sweep tasks share: block spawning, zone/constraint checks and a corridor-checking push oracle."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from nlap_local.env.actions import SWEEP, Action, PlanarPose, StepResult
from nlap_local.sim.spatula import BLADE_HALF, PUSH_END_OFFSET, PUSH_START_OFFSET
from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.goals import in_workspace
from nlap_local.tasks.placement import rest_z
from nlap_local.tasks.pools import FIRST_HALF, SECOND_HALF, Pools
from nlap_local.tasks.prompt import fill, object_image
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, TablePose, Zone

if TYPE_CHECKING:
    from nlap_local.tasks.episode import Episode, EpisodeState

COUNTS, COUNT_P = (1, 2, 3), (0.5, 0.25, 0.25)
DETERMINERS = (("any", 1), ("one", 1), ("two", 2), ("three", 3))
CORNERS = ((0.57, -0.22), (0.58, 0.03))
BLOCK = 0.03
POINT_OFFSETS = tuple((sx * 0.01, sy * 0.01) for sx in (-1, 1) for sy in (-1, 1))  # the 0.02 m grid, seen from above
PROP_YAW = -math.pi / 2
# push geometry: the sim's blade lands PUSH_START_OFFSET behind the start and stops PUSH_END_OFFSET short
BLADE_HALF_T, BLADE_HALF_W = BLADE_HALF[0], BLADE_HALF[1]
MARGIN = 0.002
WORST = BLOCK / 2 * math.sqrt(2)  # half extent of a block seen along its diagonal
SIDESTEPS = tuple((r * math.cos(math.radians(a)), r * math.sin(math.radians(a)))
                  for r in (0.045, 0.07) for a in range(0, 360, 30))


def _count(spec: EpisodeSpec) -> int:
    value = spec.param("count")
    assert isinstance(value, int)
    return value


def sample_points(pose: TablePose) -> list[tuple[float, float]]:
    """The block's sample points in the plane (spec 5.12)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return [(pose.x + c * dx - s * dy, pose.y + s * dx + c * dy) for dx, dy in POINT_OFFSETS]


def all_inside(pose: TablePose, zone: Zone) -> bool:
    return all(zone.contains(x, y) for x, y in sample_points(pose))


def any_inside(pose: TablePose, zone: Zone) -> bool:
    return any(zone.contains(x, y) for x, y in sample_points(pose))


def extent(yaw: float, direction: np.ndarray) -> float:
    """Half extent of a block with this yaw along a unit direction."""
    phi = yaw - math.atan2(float(direction[1]), float(direction[0]))
    return BLOCK / 2 * (abs(math.cos(phi)) + abs(math.sin(phi)))


def blade_back(me: float) -> float:
    """How far behind the block centre the blade lands: clear of a block of half extent `me`."""
    return me + BLADE_HALF_T + MARGIN


def in_swept_area(other: TablePose, block: np.ndarray, me: float, spot: np.ndarray) -> bool:
    """Would `other` be hit by the blade (or the pushed block, half extent `me`) carrying `block` to `spot`?"""
    length = float(np.linalg.norm(spot - block))
    d = (spot - block) / length
    rel = np.array([other.x, other.y]) - block
    along = float(np.dot(rel, d))
    lateral = abs(float(rel[0] * d[1] - rel[1] * d[0]))
    e = extent(other.yaw, d)
    behind = blade_back(me) + BLADE_HALF_T + e + MARGIN
    return -behind < along < length + me + e + MARGIN and lateral < BLADE_HALF_W + e + MARGIN


def segment_hits_box(a: np.ndarray, b: np.ndarray, box: Zone, pad: float) -> bool:
    """Does the segment a-b come within `pad` of the box (box grown by pad; Liang-Barsky clipping)?"""
    lo = (box.x_min - pad, box.y_min - pad)
    hi = (box.x_max + pad, box.y_max + pad)
    t0, t1 = 0.0, 1.0
    for axis in (0, 1):
        d = float(b[axis] - a[axis])
        if abs(d) < 1e-12:
            if not lo[axis] <= a[axis] <= hi[axis]:
                return False
            continue
        ta, tb = (lo[axis] - a[axis]) / d, (hi[axis] - a[axis]) / d
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 > t1:
            return False
    return True


class SweepTask(Task):
    """Shared by sweep_without_exceeding and sweep_without_touching; subclasses set the layout."""

    primitive = SWEEP
    moves_unnamed = True
    default_pools = Pools(("small block",), (), FIRST_HALF, SECOND_HALF)
    training_shapes = ("small block",)
    verb: str
    distractor_spread: float
    rect_size: tuple[float, float]
    rect_center: tuple[float, float]

    # -- sampling ---------------------------------------------------------------------------------------
    def line(self, draw: Draw) -> tuple[float, float, float]:
        """(centre x, length along y, width along x) of the constraint line."""
        raise NotImplementedError

    def zone(self, line_x: float) -> Zone:
        raise NotImplementedError

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        n = int(draw.rng.choice(COUNTS, p=COUNT_P))
        dets = [d for d in DETERMINERS if d[1] <= n] + [("all", n)]
        det, count = dets[int(draw.rng.integers(len(dets)))]
        swept_tex = draw.choice(p.dragged_textures)
        distractor_tex = draw.other(p.dragged_textures, [swept_tex])
        rect_tex = draw.choice(p.base_textures)
        line_tex = draw.other(p.base_textures, [rect_tex])
        line_x, length, width = self.line(draw)
        rect = draw.add("bounds", "three-sided rectangle", rect_tex, fixed=True, size=(*self.rect_size, 0.0),
                        pose=TablePose(*self.rect_center, 0.0, PROP_YAW))
        line = draw.add("constraint", "line", line_tex, fixed=True, size=(length, width, 0.001),
                        pose=TablePose(line_x, 0.0, 0.0, PROP_YAW))
        order = draw.rng.permutation(2)
        swept = self.blocks(draw, "swept", n, CORNERS[order[0]], 0.18, swept_tex, [])
        self.blocks(draw, "distractor", n, CORNERS[order[1]], self.distractor_spread, distractor_tex, swept)
        zone = self.zone(line_x)
        constraint = Zone(line_x - width / 2, line_x + width / 2, -length / 2, length / 2)
        words = {"det": det}
        prompt = fill(self.template, words, [object_image("swept_obj", swept[0], scale=7.0),
                                             object_image("bounds", rect), object_image("constraint", line)])
        goals = [Goal(b.key, zone=zone) for b in swept]
        return self.episode(draw, seed, prompt, goals, [f"distractor_{i + 1}" for i in range(n)],
                            count=count, zone=zone, constraint=constraint, determiner=det)

    def blocks(self, draw: Draw, prefix: str, n: int, corner: tuple[float, float], spread: float, texture: str,
               others: Sequence[ObjectSpec]) -> list[ObjectSpec]:
        """n small blocks at corner + U(0, spread)^2 with random yaw, redrawn outside the workspace or on a block."""
        out = []
        placed = [o for o in draw.objects if o.shape == "small block"]
        for i in range(n):
            while True:
                x = corner[0] + float(draw.rng.uniform(0, spread))
                y = corner[1] + float(draw.rng.uniform(0, spread))
                clear = all(math.hypot(x - o.pose.x, y - o.pose.y) > 1.5 * BLOCK for o in placed)
                if in_workspace(TablePose(x, y)) and x <= 0.75 - BLOCK / 2 and clear:
                    break
            yaw = float(draw.rng.uniform(0, 2 * math.pi))
            obj = draw.add(f"{prefix}_{i + 1}", "small block", texture,
                           pose=TablePose(x, y, rest_z("small block") + 0.001, yaw))
            placed.append(obj)
            out.append(obj)
        return out

    # -- judging ----------------------------------------------------------------------------------------
    def evaluate(self, state: EpisodeState, poses: Mapping[str, TablePose], hit: Sequence[int]) -> StepResult:
        spec = state.spec
        zone, constraint = spec.param("zone"), spec.param("constraint")
        assert isinstance(zone, Zone) and isinstance(constraint, Zone)
        count = _count(spec)
        tracker = state.tracker
        for i, goal in enumerate(tracker.goals):
            if not tracker.achieved[i] and all_inside(poses[goal.obj], zone):
                tracker.achieved[i] = True  # counted once, never uncounted (spec 5.12)
        swept = [g.obj for g in tracker.goals]
        if any(any_inside(poses[k], constraint) for k in swept):
            state.extra["violated"] = True
        achieved = sum(tracker.achieved)
        reason = None
        if state.extra.get("violated"):
            reason = f"a swept block {self.verb} the line"
        elif any(any_inside(poses[d], zone) for d in spec.distractors):
            reason = "a distractor block entered the zone"
        elif achieved > count:
            reason = f"{achieved} blocks swept in, {count} asked for"
        elif any(not in_workspace(poses[k]) for k, done in zip(swept, tracker.achieved, strict=True) if not done):
            reason = "a swept block left the workspace"
        if reason:
            return StepResult(False, True, reason, state.step)
        if achieved == count:
            return StepResult(True, False, f"{count} block(s) swept into the zone", state.step)
        return StepResult(False, False, f"{achieved} of {count} blocks in the zone", state.step)

    def watch(self, episode: Episode) -> Callable[[], None]:
        """During a push: latch the constraint as violated once any swept block touches the line."""
        constraint = episode.spec.param("constraint")
        assert isinstance(constraint, Zone)
        swept = [g.obj for g in episode.spec.goals]

        def check() -> None:
            if not episode.state.extra.get("violated"):
                poses = episode.poses()
                if any(any_inside(poses[k], constraint) for k in swept):
                    episode.state.extra["violated"] = True

        return check

    # -- oracle -----------------------------------------------------------------------------------------
    def spots(self, zone: Zone) -> list[tuple[float, float]]:
        """Where the oracle may leave a block inside the zone."""
        raise NotImplementedError

    def spot_cost(self, spot: tuple[float, float]) -> float:
        """A preference among spots, added to the route cost."""
        return 0.0

    def routes(self, start: tuple[float, float], spot: tuple[float, float]) -> list[list[tuple[float, float]]]:
        """Way-point lists from a block to a spot: the task's own routes, and the same after a short
        sidestep that frees a block wedged against its neighbours."""
        own = self.direct_routes(start, spot)
        steps = [(start[0] + dx, start[1] + dy) for dx, dy in SIDESTEPS]
        return own + [[step, *self.direct_routes(step, spot)[0]] for step in steps
                      if in_workspace(TablePose(*step)) and step[0] <= 0.75 - BLOCK]

    def direct_routes(self, start: tuple[float, float], spot: tuple[float, float]) -> list[list[tuple[float, float]]]:
        """Way-point lists from a block to a spot, best first."""
        return [[spot]]

    def oracle(self, episode: Episode) -> Action | None:
        """Push the unfinished block with the cheapest clear route; a route of several pushes is followed
        to its end (its block may already count as swept in while it still blocks a lane)."""
        spec, tracker, extra = episode.spec, episode.state.tracker, episode.state.extra
        poses = episode.poses()
        plan: list[tuple[str, tuple[float, float]]] = extra.setdefault("oracle_plan", [])
        if plan:
            key, there = plan.pop(0)
            return push_action(poses[key], there)
        if sum(tracker.achieved) >= int(spec.param("count")):  # type: ignore[call-overload]
            return None
        best = self.best_route(spec, tracker.achieved, poses)
        if best is None:
            return None
        key, route = best
        plan.extend((key, point) for point in route[1:])
        return push_action(poses[key], route[0])

    def best_route(self, spec: EpisodeSpec, achieved: Sequence[bool],
                   poses: Mapping[str, TablePose]) -> tuple[str, list[tuple[float, float]]] | None:
        """(block, way-points) to push next: the first move of the cheapest order in which every block still
        needed has a clear route once the earlier ones sit at their spots (a small look-ahead: pushing the
        nearest block first can wall off the others)."""
        need = _count(spec) - sum(achieved)
        todo = [g.obj for g, done in zip(spec.goals, achieved, strict=True) if not done]
        best: tuple[float, str, list[tuple[float, float]]] | None = None
        for order in itertools.permutations(todo, min(need, len(todo))):
            virtual, total, first = dict(poses), 0.0, None
            for key in order:
                found = self.cheapest(spec, key, virtual)
                if found is None:
                    break
                cost, route = found
                total += cost
                first = first or (key, route)
                d = np.asarray(route[-1]) - np.asarray(route[-2] if len(route) > 1 else (virtual[key].x, virtual[key].y))
                virtual[key] = TablePose(route[-1][0], route[-1][1], 0.0, math.atan2(float(d[1]), float(d[0])))
            else:
                if first is not None and (best is None or total < best[0]):
                    best = (total, *first)
        if best is None and todo:  # no full plan: at least make progress with the cheapest single move
            singles = [(found, key) for key in todo if (found := self.cheapest(spec, key, poses)) is not None]
            if singles:
                (cost, route), key = min(singles, key=lambda item: item[0][0])
                best = (cost, key, route)
        return None if best is None else (best[1], best[2])

    def cheapest(self, spec: EpisodeSpec, key: str,
                 poses: Mapping[str, TablePose]) -> tuple[float, list[tuple[float, float]]] | None:
        """The cheapest clear route of block `key` to a free spot, with its cost."""
        zone, constraint = spec.param("zone"), spec.param("constraint")
        assert isinstance(zone, Zone) and isinstance(constraint, Zone)
        me = poses[key]
        others = [p for k, p in poses.items() if k != key and spec.object_spec(k).shape == "small block"]
        best: tuple[float, list[tuple[float, float]]] | None = None
        for spot in self.spots(zone):
            if any(math.hypot(spot[0] - o.x, spot[1] - o.y) < 2 * BLOCK for o in others):
                continue
            for route in self.routes((me.x, me.y), spot):
                cost = self.route_cost(me, route, others, constraint)
                if cost is not None and (best is None or cost + self.spot_cost(spot) < best[0]):
                    best = (cost + self.spot_cost(spot), route)
        return best

    def route_cost(self, me: TablePose, route: list[tuple[float, float]], others: list[TablePose],
                   constraint: Zone) -> float | None:
        """Length of the route plus a cost per push, or None when a push would hit a block or the line."""
        cost, here = 0.0, np.array([me.x, me.y])
        for k, point in enumerate(route):
            there = np.asarray(point)
            length = float(np.linalg.norm(there - here))
            if length < 1e-6:
                continue
            size = extent(me.yaw, (there - here) / length) if k == 0 else WORST
            if any(in_swept_area(o, here, size, there) for o in others):
                return None
            if segment_hits_box(here, there, constraint, WORST + 0.006):
                return None
            cost += length + 0.1
            here = there
        return cost


def push_action(me: TablePose, spot: tuple[float, float]) -> Action:
    """The push that carries the block `me` to `spot`: the blade lands just behind it and stops short."""
    from nlap_local.tasks.episode import clip_xy

    b, s = np.array([me.x, me.y]), np.asarray(spot)
    d = (s - b) / max(float(np.linalg.norm(s - b)), 1e-9)
    size = extent(me.yaw, d)
    start = clip_xy(*(b - (blade_back(size) - PUSH_START_OFFSET) * d))
    end = clip_xy(*(s + (PUSH_END_OFFSET - size - BLADE_HALF_T) * d))
    return Action(PlanarPose(*start), PlanarPose(*end))
