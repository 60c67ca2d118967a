"""The Task base class: pure episode sampling plus the default success rules and oracle hooks."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from nlap_local.env.actions import PICK_AND_PLACE, Action, StepResult
from nlap_local.env.view import TaskFacts, vima_role
from nlap_local.tasks.goals import GoalTracker, distractor_violation, left_workspace
from nlap_local.tasks.placement import (
    Occupancy,
    SamplingError,
    hollow_conflict,
    rest_z,
    sample_pose,
    sample_size,
)
from nlap_local.tasks.pools import (
    BASE_OBJ,
    BASES_6,
    DRAGGED_19,
    DRAGGED_OBJ,
    FIRST_HALF,
    NOVEL_BASES,
    NOVEL_DRAGGED,
    SECOND_HALF,
    TRAINING_TEXTURES,
    Pools,
    check_level,
)
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, Prompt, TablePose

if TYPE_CHECKING:
    from nlap_local.tasks.episode import Episode, EpisodeState

EPISODE_TRIES = 10
TexturePair = tuple[tuple[str, ...], tuple[str, ...]]  # (dragged, base) textures
HOLLOW_BASES = ("frame", "square")
SPAWN_GAP = 0.002
START_MARGIN = 0.01  # settling moves objects a few mm


class Draw:
    """Sampling state for one episode: the rng, the pools, and the objects placed so far."""

    def __init__(self, rng: np.random.Generator, pools: Pools, level: str) -> None:
        self.rng = rng
        self.pools = pools
        self.level = level
        self.objects: list[ObjectSpec] = []
        self.occupancy = Occupancy()

    def choice(self, seq: Sequence[Any]) -> Any:
        """One element, uniformly."""
        return seq[int(self.rng.integers(len(seq)))]

    def sample(self, seq: Sequence[Any], n: int) -> list[Any]:
        """n distinct elements, uniformly, in random order."""
        return [seq[i] for i in self.rng.choice(len(seq), size=n, replace=False)]

    def other(self, seq: Sequence[Any], exclude: Sequence[Any]) -> Any:
        """One element not in `exclude`."""
        left = [s for s in seq if s not in exclude]
        if not left:
            raise SamplingError(f"nothing left to draw once {list(exclude)} are excluded")
        return self.choice(left)

    def hollow(self) -> list[ObjectSpec]:
        """Placed frames and squares: nothing may spawn on or inside them."""
        return [o for o in self.objects if o.shape in HOLLOW_BASES]

    def add(self, key: str, shape: str, texture: str, *, fixed: bool = False, pose: TablePose | None = None,
            avoid: Sequence[ObjectSpec] = (), size: tuple[float, float, float] | None = None,
            scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> ObjectSpec:
        """Place an object: at `pose`, or at a random free pose not hollow-conflicting with `avoid`."""
        size = size or sample_size(self.rng, shape)
        if pose is None:
            # spawn just above the resting height (the original drops from the nominal height, spec 9.7)
            p = sample_pose(self.rng, self.occupancy, size, avoid)
            pose = TablePose(p.x, p.y, rest_z(shape, scale) + (0.0 if fixed else SPAWN_GAP), p.yaw)
        obj = ObjectSpec(key, shape, texture, pose, size, fixed, scale)
        self.objects.append(obj)
        self.occupancy.add(obj)
        return obj

    def random_pose(self, size: Sequence[float], avoid: Sequence[ObjectSpec] = ()) -> TablePose:
        """A free pose without placing anything there."""
        return sample_pose(self.rng, self.occupancy, size, avoid)


def conflicts(pose: TablePose, size: tuple[float, float, float], others: Sequence[ObjectSpec]) -> bool:
    """Hollow-object test of a candidate against a list of objects."""
    return any(hollow_conflict((pose, size), o) for o in others)


class Task:
    """One VIMA-Bench task.

    Subclasses set the class attributes and implement `generate` (pure: rng -> EpisodeSpec); they
    override `evaluate` (success/failure after each step) and `oracle` (next action from privileged
    state) only where the defaults below do not fit.
    """

    id: ClassVar[str]
    number: ClassVar[int]
    title: ClassVar[str]
    # Bump when an episode changes: what a seed samples, or how a step is judged. Records carry it, a
    # resume refuses a change, and the golden test fails on a changed episode with the same version.
    version: ClassVar[int]
    primitive: ClassVar[str] = PICK_AND_PLACE
    oracle_max_steps: ClassVar[int]
    template: ClassVar[str]
    # "every_step", "at_end" (checked once all goals are met) or "none"
    distractor_check: ClassVar[str] = "every_step"
    distractor_yaw: ClassVar[bool] = False
    # follow_motion / follow_order: a step that completes no goal fails the episode
    must_progress: ClassVar[bool] = False
    # the oracle works through the current goals in listed order instead of farthest first
    oracle_in_order: ClassVar[bool] = False
    # The instruction moves objects no picture shows ("all objects with the same texture as ...", the old
    # neighbour, "sweep two ..."): our matching mode lets a plan move any object but the matched bases.
    moves_unnamed: ClassVar[bool] = False
    # The destination is named in words ("into the purple swirl object"): any object's position is one.
    places_unnamed: ClassVar[bool] = False
    # Success depends on the objects' yaw: describers report each scene object's rotation.
    rotates: ClassVar[bool] = False
    # The task whose in-context example the paper shows for this one (NLAP.md 7); None: its own.
    example_task: ClassVar[str | None] = None
    # Levels and pools (spec 3.5, 5 and 6), combined by `pools(level)`. The defaults are a training task's.
    levels: ClassVar[tuple[str, ...]] = ("L1", "L2", "L3")
    default_pools: ClassVar[Pools] = Pools(DRAGGED_19, BASES_6, FIRST_HALF, SECOND_HALF)  # L4; L3's textures
    training_shapes: ClassVar[tuple[str, ...]] = DRAGGED_OBJ  # L1 and L2
    training_bases: ClassVar[tuple[str, ...]] = BASE_OBJ
    training_textures: ClassVar[tuple[TexturePair, TexturePair]] = TRAINING_TEXTURES  # at L1, at L2
    novel_shapes: ClassVar[tuple[str, ...]] = NOVEL_DRAGGED  # L3
    novel_bases: ClassVar[tuple[str, ...]] = NOVEL_BASES

    @property
    def facts(self) -> TaskFacts:
        """What an agent may know of this task (env.view.TaskFacts)."""
        return TaskFacts(self.id, self.primitive, self.step_budget, self.rotates, self.example_task or self.id,
                         self.moves_unnamed, self.places_unnamed)

    def picture_role(self, name: str, kind: str) -> str:
        """What prompt picture `name` is for (env.view.ROLES), read off VIMA's placeholder names."""
        return vima_role(name, kind)

    @property
    def step_budget(self) -> int:
        """Steps an agent gets: the oracle's budget plus VIMA's two bonus steps."""
        return self.oracle_max_steps + 2

    def pools(self, level: str) -> Pools:
        """What the task draws from at `level`: the training shapes with L1's or L2's textures, the novel
        shapes over its default textures at L3, its defaults at L4."""
        check_level(self.id, level, self.levels)
        if level == "L4":
            return self.default_pools
        if level == "L3":
            return replace(self.default_pools, dragged_shapes=self.novel_shapes,
                           base_shapes=self._bases(self.novel_bases))
        dragged, base = self.training_textures[("L1", "L2").index(level)]
        return Pools(self.training_shapes, self._bases(self.training_bases), dragged, base)

    def _bases(self, bases: tuple[str, ...]) -> tuple[str, ...]:
        """`bases`, or none for a task without bases at L4 (rotate, rearrange, the sweeps, ...)."""
        return bases if self.default_pools.base_shapes else ()

    def sample(self, seed: int, level: str) -> EpisodeSpec:
        """The episode for `seed` at `level`; the same seed always gives the same spec."""
        pools = self.pools(level)
        rng = np.random.default_rng(seed)
        last: SamplingError | None = None
        for _ in range(EPISODE_TRIES):
            try:
                spec = self.generate(Draw(rng, pools, level), seed)
                self.check_solvable(spec)
                return spec
            except SamplingError as exc:  # the original raises and the evaluation retries: redraw
                last = exc
        raise SamplingError(f"{self.id}: could not sample an episode for seed {seed} at {level}: {last}")

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        """Draw objects, poses, prompt and goals from `draw.rng`."""
        raise NotImplementedError

    def check_solvable(self, spec: EpisodeSpec) -> None:
        """Reject a layout that breaks the every-step distractor rule before anything moved.

        With the 0.125 m tolerance of same_texture/same_shape, the spec's placement can put a target
        that close to the distractor (~0.5 % of episodes), failing the episode at once.
        """
        if self.distractor_check != "every_step" or not spec.distractors:
            return
        initial = {o.key: o.pose for o in spec.objects}
        tracker = GoalTracker(spec.goals, initial)
        reason = distractor_violation(tracker, spec.distractors, initial, self.distractor_yaw, margin=START_MARGIN)
        if reason:
            raise SamplingError(f"unsolvable layout: {reason}")

    def episode(self, draw: Draw, seed: int, prompt: Prompt, goals: Sequence[Goal],
                distractors: Sequence[str] = (), **params: object) -> EpisodeSpec:
        """Assemble the spec from what `generate` drew."""
        return EpisodeSpec(self.id, draw.level, seed, self.primitive, self.step_budget, tuple(draw.objects), prompt,
                           tuple(goals), tuple(distractors), tuple(sorted(params.items())))

    def build(self, spec: EpisodeSpec) -> Episode:
        """The episode made real in a fresh simulator world (imports PyBullet)."""
        from nlap_local.tasks.episode import Episode

        return Episode.build(self, spec)

    # -- runtime hooks, called by nlap_local.tasks.episode.Episode ------------------------------------------

    def evaluate(self, state: EpisodeState, poses: Mapping[str, TablePose], hit: Sequence[int]) -> StepResult:
        """Success/failure after a step whose goal update achieved the goals `hit` (spec 5.0 defaults)."""
        tracker, spec = state.tracker, state.spec
        reason = left_workspace(tracker.pending_objects(), poses)
        if reason is None and self.must_progress and state.step > 0 and not tracker.done \
                and not any(not tracker.goals[i].oracle_only for i in hit):
            reason = "the step did not complete the next move"
        if reason is None and self.distractor_check == "every_step":
            reason = distractor_violation(tracker, spec.distractors, poses, self.distractor_yaw)
        if reason is None and tracker.done and self.distractor_check == "at_end":
            reason = distractor_violation(tracker, spec.distractors, poses, self.distractor_yaw)
        if reason is not None:
            return StepResult(False, True, reason, state.step)
        if tracker.done:
            return StepResult(True, False, "all goals achieved", state.step)
        agent = [a for g, a in zip(tracker.goals, tracker.achieved, strict=True) if not g.oracle_only]
        return StepResult(False, False, f"{sum(agent)} of {len(agent)} goals achieved", state.step)

    def watch(self, episode: Episode) -> Callable[[], None] | None:
        """A check to run every few physics steps while a primitive moves things (sweep constraints)."""
        return None

    def oracle(self, episode: Episode) -> Action | None:
        """Next action: move the pending object farthest from its nearest target onto that target."""
        tracker = episode.state.tracker
        poses = episode.poses()
        best: tuple[float, int, int] | None = None
        for i in tracker.current(oracle=True):
            pose = poses[tracker.goals[i].obj]
            dists = [math.hypot(pose.x - p.x, pose.y - p.y) for p in tracker.points[i]]
            j = int(np.argmin(dists))
            if best is None or dists[j] > best[0]:
                best = (dists[j], i, j)
            if self.oracle_in_order:
                break
        if best is None:
            return None
        _, i, j = best
        return episode.move_to(tracker.goals[i].obj, tracker.points[i][j])
