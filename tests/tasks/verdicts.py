"""What the failing-verdict tests share: seeds with a needed layout, moves, misses and verdict assertions."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from nlap_local.env.actions import Action, PlanarPose, StepResult
from nlap_local.sim.effectors import probe
from nlap_local.sim.types import BodyPose
from nlap_local.sim.vocab import ACTION_LOW
from nlap_local.tasks.base import Task
from nlap_local.tasks.episode import Episode
from nlap_local.tasks.goals import Point
from nlap_local.tasks.spec import EpisodeSpec

L1 = "L1"


def first_seed(task: Task, wanted: Callable[[EpisodeSpec], bool], level: str = L1) -> int:
    """The lowest seed whose episode has the layout a test needs (layout changes pick another seed)."""
    for seed in range(200):
        if wanted(task.sample(seed, level)):
            return seed
    raise AssertionError(f"{task.id}: no seed in 0..199 samples the layout this test needs")


def target(episode: Episode, goal: int = 0) -> Point:
    """Goal `goal`'s resolved target (its only one in these tasks)."""
    return episode.state.tracker.points[goal][0]


def distance(episode: Episode, key: str, point: Point) -> float:
    pose = episode.poses()[key]
    return math.hypot(pose.x - point.x, pose.y - point.y)


def yaw_off(episode: Episode, key: str, point: Point) -> float:
    assert point.yaw is not None
    d = (episode.poses()[key].yaw - point.yaw) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


def free_point(episode: Episode, mover: str | None = None, avoid: Sequence[Point] = ()) -> Point:
    """The grid point farthest from every object but `mover`, every goal target and `avoid`."""
    keep = [Point(p.x, p.y) for k, p in episode.poses().items() if k != mover]
    keep += [p for points in episode.state.tracker.points for p in points]
    keep += list(avoid)
    best: tuple[float, Point] | None = None
    for x in np.linspace(0.32, 0.68, 10):
        for y in np.linspace(-0.42, 0.42, 22):
            gap = min(math.hypot(p.x - x, p.y - y) for p in keep)
            if best is None or gap > best[0]:
                best = (gap, Point(float(x), float(y)))
    assert best is not None
    return best[1]


def offset(episode: Episode, centre: Point, dist: float, mover: str) -> Point:
    """`centre` moved `dist` in whichever direction leaves most room from the objects not on `centre`."""
    others = [p for k, p in episode.poses().items()
              if k != mover and math.hypot(p.x - centre.x, p.y - centre.y) > 0.03]
    best: tuple[float, Point] | None = None
    for k in range(16):
        a = 2 * math.pi * k / 16
        x, y = centre.x + dist * math.cos(a), centre.y + dist * math.sin(a)
        if not (0.3 <= x <= 0.7 and -0.45 <= y <= 0.45):
            continue
        gap = min((math.hypot(p.x - x, p.y - y) for p in others), default=math.inf)
        if best is None or gap > best[0]:
            best = (gap, Point(x, y, centre.yaw))
    assert best is not None
    return best[1]


def place(episode: Episode, key: str, point: Point) -> StepResult:
    """Step the pick-and-place that lands `key`'s origin on `point` (turned to point.yaw, if set)."""
    return episode.step(episode.move_to(key, point))


def miss(episode: Episode) -> Action:
    """A pick on bare table: the suction finds nothing and the step is spent."""
    spot = free_point(episode)
    return Action(PlanarPose(spot.x, spot.y), PlanarPose(spot.x, spot.y))


def swapped(episode: Episode) -> Action:
    """The base picked to be put onto the dragged object: the roles swapped."""
    return Action(PlanarPose(*episode.pick_point("base")), PlanarPose(*episode.pick_point("dragged")))


def fixed_pick(reason: str, episode: Episode) -> str:
    """The verdict's reason after a step whose pick landed on the fixed base."""
    shape, body = episode.spec.object_spec("base").shape, episode.bodies["base"]
    return f"{reason} (the {shape} (body {body}) is fixed and cannot be picked)"


def turned(point: Point, by: float) -> Point:
    """The same place, at a yaw `by` away from the point's."""
    assert point.yaw is not None
    return Point(point.x, point.y, point.yaw + by)


def missed(reason: str, action: Action) -> str:
    """The verdict's reason after a step whose pick found nothing."""
    return f"{reason} (nothing to pick at ({action.start.x:.3f}, {action.start.y:.3f}))"


def teleport(episode: Episode, key: str, x: float, y: float) -> None:
    """Move an object directly in the simulator (keeping its height and yaw) and let it settle."""
    body = episode.bodies[key]
    pose = episode.world.pose(body)
    episode.world.set_pose(body, BodyPose((x, y, pose.position[2] + 0.005), pose.orientation))
    episode.world.settle()


def assert_running(result: StepResult, reason: str) -> None:
    """Neither success nor failure yet: the episode goes on."""
    assert (result.success, result.failure, result.reason, result.done) == (False, False, reason, False)


def assert_over(episode: Episode, result: StepResult, *, success: bool, reason: str) -> None:
    """The final verdict, and the episode really is over: a further step changes nothing."""
    verdict = (result.success, result.failure, result.reason, result.done)
    assert verdict == (success, not success, reason, True)
    steps = episode.state.step
    assert episode.step(miss(episode)) is result and episode.state.step == steps


def assert_failed(episode: Episode, result: StepResult, reason: str) -> None:
    assert_over(episode, result, success=False, reason=reason)


def assert_succeeded(episode: Episode, result: StepResult) -> None:
    assert_over(episode, result, success=True, reason="all goals achieved")


def flat_base(spec: EpisodeSpec) -> bool:
    return spec.object_spec("base").shape in ("frame", "square")


def near(episode: Episode, centre: Point, radius: float, skip: set[str]) -> Point:
    """The point `radius` from `centre`, well inside the workspace, farthest from every object not in `skip`."""
    poses = episode.poses()
    others = [p for k, p in poses.items() if k not in skip]
    best: tuple[float, Point] | None = None
    for degrees in range(0, 360, 10):
        a = math.radians(degrees)
        x, y = centre.x + radius * math.cos(a), centre.y + radius * math.sin(a)
        if not (0.3 <= x <= 0.7 and -0.45 <= y <= 0.45):
            continue
        clearance = min((math.hypot(x - p.x, y - p.y) for p in others), default=math.inf)
        if best is None or clearance > best[0]:
            best = (clearance, Point(x, y))
    assert best is not None
    return best[1]


def over_the_edge(episode: Episode, key: str) -> Action:
    """Pick `key` as far along +x from its origin as the suction probe still meets it and place that point
    on the action box's near edge (x = 0.25): the origin lands outside the workspace, as an agent can do."""
    pose = episode.poses()[key]
    body = episode.bodies[key]
    offset = max(d / 1000 for d in range(0, 80, 5) if probe(episode.world, (pose.x + d / 1000, pose.y))[0] == body)
    assert offset >= 0.02
    return Action(PlanarPose(pose.x + offset, pose.y), PlanarPose(ACTION_LOW[0], pose.y))
