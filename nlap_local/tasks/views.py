"""A built kit episode split along the agent/benchmark line: the agent's view and the privileged side."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from nlap_local.env.actions import SWEEP, Action, PlanarPose, StepResult
from nlap_local.env.privileged import ObjectLabel, OracleAction, OracleRun
from nlap_local.env.source import OpenEpisode
from nlap_local.env.view import VIEWS, CameraImage, PromptPicture, PromptView, TaskFacts

if TYPE_CHECKING:
    from nlap_local.tasks.base import Task
    from nlap_local.tasks.episode import Episode

KIT = "kit"  # the bench name of the kit's own re-created tasks


class KitView:
    """A kit episode as an agent sees it (env.view.EpisodeView): pictures and the verdict, never the spec."""

    bench = KIT

    def __init__(self, task: Task, episode: Episode) -> None:
        spec = episode.spec
        self.task, self.level, self.seed = spec.task, spec.level, spec.seed
        self.facts: TaskFacts = task.facts
        self.__episode = episode
        self.__roles = task.picture_role
        self.__prompt: PromptView | None = None

    @property
    def prompt(self) -> PromptView:
        """The prompt's text and its pictures (rendered once, in a private world)."""
        if self.__prompt is None:
            episode = self.__episode
            rendered = episode.rendered_prompt()
            pictures = tuple(PromptPicture(a.name, a.kind, self.__roles(a.name, a.kind), rendered[a.name].images)
                             for a in episode.spec.prompt.assets)
            self.__prompt = PromptView(episode.spec.prompt.text, pictures)
        return self.__prompt

    @property
    def result(self) -> StepResult:
        return self.__episode.result

    @property
    def steps_taken(self) -> int:
        return self.__episode.state.step

    @property
    def steps_left(self) -> int:
        return self.__episode.steps_left

    def observe(self, views: Sequence[str] = VIEWS) -> dict[str, CameraImage]:
        return self.__episode.world.render_views(views)

    def step(self, action: Action) -> StepResult:
        return self.__episode.step(action)


class KitPrivileged:
    """What only the kit knows about one of its episodes (env.privileged.Privileged)."""

    def __init__(self, task: Task, episode: Episode) -> None:
        self.task = task
        self.episode = episode

    def picture_labels(self, name: str) -> dict[int, ObjectLabel]:
        shown = self.episode.rendered_prompt()[name]
        return {body: ObjectLabel(o.key, o.shape, o.texture, o.pose.yaw) for body, o in shown.bodies.items()}

    def scene_labels(self) -> dict[int, ObjectLabel]:
        poses = self.episode.poses()
        return {self.episode.bodies[o.key]: ObjectLabel(o.key, o.shape, o.texture, poses[o.key].yaw)
                for o in self.episode.spec.objects}

    def poses(self) -> dict[str, PlanarPose]:
        return {key: PlanarPose(p.x, p.y, p.yaw) for key, p in self.episode.poses().items()}

    def probe(self, x: float, y: float) -> int:
        from nlap_local.sim.effectors import probe

        return probe(self.episode.world, (x, y))[0]

    def key_of(self, segm: int) -> str | None:
        return self.episode.keys.get(segm)

    def oracle_run(self) -> OracleRun:
        """The oracle on a scratch build of the same spec (builds are deterministic: the same body ids)."""
        out = []
        with self.task.build(self.episode.spec) as scratch:
            while not scratch.result.done:
                action = scratch.oracle_action()
                if action is None:
                    break
                out.append(OracleAction(action, _acted_on(scratch, action)))
            return OracleRun(tuple(out), scratch.result.success, scratch.result.reason)


def _acted_on(episode: Episode, action: Action) -> int:
    """Step `action` and return the body it was meant for: what the suction touches, or what the push moved most."""
    from nlap_local.sim.effectors import probe

    if episode.spec.primitive != SWEEP:
        body = probe(episode.world, (action.start.x, action.start.y))[0]
        episode.step(action)
        return body
    before = episode.poses()
    episode.step(action)
    after = episode.poses()
    shift = {k: math.dist((before[k].x, before[k].y), (after[k].x, after[k].y)) for k in before}
    return episode.bodies[max(shift, key=lambda k: shift[k])]


def open_episode(task: Task, episode: Episode) -> OpenEpisode:
    """A built episode as the two sides a bench hands out; closing it closes the episode."""
    return OpenEpisode(KitView(task, episode), KitPrivileged(task, episode), episode.close)
