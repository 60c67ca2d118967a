"""A built episode: the spec made real in a sim World, stepped by planar actions and judged by its task."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import TYPE_CHECKING, Any, Protocol

from nlap_local.core.angles import wrap_angle
from nlap_local.env.actions import SWEEP, Action, PlanarPose, StepResult
from nlap_local.sim.vocab import ACTION_HIGH, ACTION_LOW, SHAPES
from nlap_local.tasks.goals import GoalTracker, Point
from nlap_local.tasks.spec import EpisodeSpec, ObjectSpec, TablePose

if TYPE_CHECKING:
    from nlap_local.env.view import CameraImage
    from nlap_local.sim.prompt import PromptImage
    from nlap_local.sim.world import World

WATCH_EVERY = 10  # physics steps between constraint checks during a push (the original: ~25, spec 9.2)


@dataclass
class EpisodeState:
    """What the success check remembers between steps (mutable; owned by one Episode)."""

    spec: EpisodeSpec
    tracker: GoalTracker
    step: int = 0
    previous: dict[str, TablePose] = field(default_factory=dict)  # poses before the last action
    extra: dict[str, Any] = field(default_factory=dict)  # task scratch: sweep counters, constraint flags


@dataclass(frozen=True, eq=False)
class RenderedAsset:
    """One prompt placeholder rendered: both views, and which spec object each body id in `segm` shows."""

    name: str
    kind: str  # "object" | "scene"
    images: dict[str, CameraImage]
    bodies: dict[int, ObjectSpec]


def to_sim(pose: TablePose) -> Any:
    from nlap_local.sim.types import BodyPose

    return BodyPose.planar(pose.x, pose.y, pose.z, pose.yaw)


def clip_xy(x: float, y: float) -> tuple[float, float]:
    """Clamp a point into the action box (spec 1.4)."""
    return (min(max(x, ACTION_LOW[0]), ACTION_HIGH[0]), min(max(y, ACTION_LOW[1]), ACTION_HIGH[1]))


class TaskRules(Protocol):
    """What an episode asks of its task while it runs (`tasks.base.Task` implements it): the verdict after a
    step, a check to run while a primitive moves things, and the oracle's next action."""

    def evaluate(self, state: EpisodeState, poses: Mapping[str, TablePose], hit: Sequence[int]) -> StepResult: ...

    def watch(self, episode: Episode) -> Callable[[], None] | None: ...

    def oracle(self, episode: Episode) -> Action | None: ...


class Episode:
    """Build with `Episode.build(task, spec)`; then `step(action)`, `oracle_action()`, `poses()`, renders."""

    def __init__(self, task: TaskRules, spec: EpisodeSpec, world: World, bodies: dict[str, int]) -> None:
        self.task = task
        self.spec = spec
        self.world = world
        self.bodies = bodies  # spec key -> sim body id
        self.keys = {b: k for k, b in bodies.items()}
        self._centre_offset = {o.key: SHAPES[o.shape].visual_center for o in spec.objects}
        self._prompt: dict[str, RenderedAsset] | None = None
        initial = self.poses()
        self.state = EpisodeState(spec, GoalTracker(spec.goals, initial), previous=initial)
        self.result = self._judge()

    @classmethod
    def build(cls, task: TaskRules, spec: EpisodeSpec) -> Episode:
        """A fresh World with the spec's objects spawned in order and settled; success is checked once."""
        from nlap_local.sim.world import World, WorldConfig

        world = World(WorldConfig(end_effector="spatula" if spec.primitive == SWEEP else "suction"))
        try:
            bodies = {}
            for obj in spec.objects:
                sim_obj = world.spawn(obj.shape, obj.texture, to_sim(obj.pose), size=obj.size, scale=obj.scale,
                                      fixed=obj.fixed)
                bodies[obj.key] = sim_obj.body_id
            world.settle()
            return cls(task, spec, world, bodies)
        except BaseException:
            world.close()
            raise

    # -- state -------------------------------------------------------------------------------------------
    def poses(self) -> dict[str, TablePose]:
        """Current pose of every object, by spec key, at its success reference point.

        That is the body origin, except for the bowl: its origin is off-centre (spec 9.5) and our bowl is
        truly concave, so objects slide to its visual centre; we judge "in the bowl" there.
        """
        out = {}
        for key, body in self.bodies.items():
            p = self.world.pose(body)
            yaw = p.yaw
            vx, vy = self._centre_offset[key]
            c, s = math.cos(yaw), math.sin(yaw)
            out[key] = TablePose(p.position[0] + c * vx - s * vy, p.position[1] + s * vx + c * vy, p.position[2], yaw)
        return out

    def scene_objects(self) -> dict[int, ObjectSpec]:
        """Body id (as in the observation's segmentation) -> the object's spec (shape, texture, key)."""
        return {self.bodies[o.key]: o for o in self.spec.objects}

    @property
    def steps_left(self) -> int:
        return self.spec.step_budget - self.state.step

    # -- acting ------------------------------------------------------------------------------------------
    def step(self, action: Action) -> StepResult:
        """Run one primitive, update the goals and return the task's verdict (a no-op once done)."""
        from nlap_local.sim.effectors import pick_and_place, push
        from nlap_local.sim.types import SimError
        from nlap_local.sim.world import Observer

        if self.result.done:
            return self.result
        self.state.previous = self.poses()
        self.state.step += 1
        start, end = action.start, action.end
        try:
            if self.spec.primitive == SWEEP:
                watch = self.task.watch(self)
                observer = None if watch is None else Observer(lambda _step: watch(), every=WATCH_EVERY)
                report = push(self.world, (start.x, start.y), (end.x, end.y), observer=observer)
            else:
                report = pick_and_place(self.world, (start.x, start.y), (end.x, end.y), pick_yaw=start.yaw,
                                        place_yaw=end.yaw)
            executed, note = report.moved_something, report.message
        except SimError as exc:  # e.g. nothing to land on: the step is spent, the world is as it is
            executed, note = False, str(exc)
        result = self._judge()
        if not result.done and self.state.step >= self.spec.step_budget:
            result = StepResult(False, True, f"step budget of {self.spec.step_budget} used up", self.state.step)
        self.result = StepResult(result.success, result.failure, result.reason if executed else
                                 f"{result.reason} ({note})", self.state.step, executed)
        return self.result

    def _judge(self) -> StepResult:
        poses = self.poses()
        hit = self.state.tracker.update(poses)
        return self.task.evaluate(self.state, poses, hit)

    def oracle_action(self) -> Action | None:
        """The oracle's next action from privileged state (None when it has nothing left to do)."""
        return self.task.oracle(self)

    def run(self, actions: Sequence[Action]) -> list[StepResult]:
        """Step a plan's actions in order until the episode is done; one result per executed action."""
        results = []
        for action in actions:
            if self.result.done:
                break
            results.append(self.step(action))
        return results

    def run_oracle(self) -> list[Action]:
        """Step the oracle's actions through `step` until done or out of budget; returns them."""
        actions = []
        while not self.result.done:
            action = self.oracle_action()
            if action is None:
                break
            actions.append(action)
            self.step(action)
        return actions

    # -- oracle helpers ----------------------------------------------------------------------------------
    def pick_point(self, key: str) -> tuple[float, float]:
        """A point on the object's upper surface that a probe from above reaches first."""
        from nlap_local.sim.effectors import probe

        body = self.bodies[key]
        pieces = sorted(self.world.footprints([body]), key=lambda p: -_area(p))
        for piece in pieces:
            cx, cy = (float(v) for v in piece.mean(axis=0))
            if probe(self.world, (cx, cy))[0] == body:
                return (cx, cy)
        cx, cy = (float(v) for v in pieces[0].mean(axis=0))
        return (cx, cy)

    def move_to(self, key: str, target: Point, pick: tuple[float, float] | None = None) -> Action:
        """The pick-and-place that lands object `key`'s origin on `target` (and turns it to target.yaw)."""
        pose = self.world.pose(self.bodies[key])
        px, py = pick or self.pick_point(key)
        delta = 0.0 if target.yaw is None else wrap_angle(target.yaw - pose.yaw)
        c, s = math.cos(delta), math.sin(delta)
        dx, dy = px - pose.position[0], py - pose.position[1]
        place = clip_xy(target.x + c * dx - s * dy, target.y + s * dx + c * dy)
        return Action(PlanarPose(px, py, 0.0), PlanarPose(place[0], place[1], delta))

    # -- rendering ---------------------------------------------------------------------------------------
    def render_views(self) -> dict[str, CameraImage]:
        """The current front and top observations."""
        return self.world.render_views()

    def rendered_prompt(self) -> dict[str, RenderedAsset]:
        """`render_prompt`'s result, rendered on first use and kept (the prompt never changes)."""
        if self._prompt is None:
            self._prompt = self.render_prompt()
        return self._prompt

    def render_prompt(self) -> dict[str, RenderedAsset]:
        """Every prompt placeholder rendered in a private world, with the body id -> object map."""
        from nlap_local.sim.prompt import PromptRenderer
        from nlap_local.sim.types import ObjectSpawn

        out = {}
        with PromptRenderer() as renderer:
            for asset in self.spec.prompt.assets:
                image: PromptImage
                if asset.kind == "object":
                    obj = asset.objects[0]
                    image = renderer.object_image(obj.shape, obj.texture, size=obj.size, scale=obj.scale)
                else:
                    image = renderer.scene_image([ObjectSpawn(o.shape, o.texture, to_sim(o.pose), o.size, o.scale)
                                                  for o in asset.objects])
                ids = [info.obj_id for info in image.obj_info]
                out[asset.name] = RenderedAsset(asset.name, asset.kind, image.images,
                                                dict(zip(ids, asset.objects, strict=True)))
        return out

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _area(poly: Any) -> float:
    x = [p[0] for p in poly]
    y = [p[1] for p in poly]
    n = len(x)
    return abs(sum(x[i] * y[(i + 1) % n] - x[(i + 1) % n] * y[i] for i in range(n))) / 2
