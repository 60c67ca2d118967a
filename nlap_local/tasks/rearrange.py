"""Task 04: rearrange the objects to match a goal scene image."""

from __future__ import annotations

from nlap_local.tasks.base import Draw, Task, conflicts
from nlap_local.tasks.placement import Occupancy, rest_z, sample_pose
from nlap_local.tasks.pools import ALL_TEXTURES, DRAGGED_19, ONE_POOL_TRAINING_TEXTURES, Pools
from nlap_local.tasks.prompt import fill, resting, scene_image
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, Prompt, TablePose, Target

COUNTS, COUNT_P = (1, 2, 3), (0.4, 0.4, 0.2)


class Rearrange(Task):
    """Visual goal reaching.

    Description: move the objects so the workspace matches the scene image.
    Randomizations: 1-3 dragged objects (p = 0.4, 0.4, 0.2) with random shapes and textures, each with a
        target pose and a start pose away from every target; with one dragged object, one distractor of
        an unused shape which with probability 0.5 sits exactly on a target.
    Success conditions: every dragged object within 0.1 m of its target; once they are, the distractor
        rule (0.1 m) must hold. Failure: that rule, a goal object leaving the workspace.
    Prompt: "Rearrange to this {scene}." where the scene shows only the dragged objects at their targets.
    """

    id = "rearrange"
    number = 4
    title = "Visual Goal Reaching"
    version = 1
    oracle_max_steps = 5
    template = "Rearrange to this {scene}."
    distractor_check = "at_end"
    default_pools = Pools(DRAGGED_19, (), ALL_TEXTURES)
    training_textures = ONE_POOL_TRAINING_TEXTURES

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        targets, starts = self.layout(draw)
        scene = [resting(t) for t in targets]
        prompt = fill(self.template, {}, [scene_image("scene", scene)])
        goals = [Goal(s.key, (Target(t.pose.x, t.pose.y),), eps=0.1) for s, t in zip(starts, targets, strict=True)]
        distractors = self.distractor(draw, targets, starts)
        goals += self.extra_goals(draw, targets, starts, distractors)
        return self.episode(draw, seed, self.prompt(prompt), goals, [d.key for d in distractors])

    def prompt(self, prompt: Prompt) -> Prompt:
        return prompt

    def layout(self, draw: Draw) -> tuple[list[ObjectSpec], list[ObjectSpec]]:
        """Target poses first, then start poses (last to first) not close to any target."""
        p = draw.pools
        k = int(draw.rng.choice(COUNTS, p=COUNT_P))
        targets = [draw.add(f"dragged_{i + 1}", draw.choice(p.dragged_shapes), draw.choice(p.dragged_textures))
                   for i in range(k)]
        current = list(targets)
        for i in reversed(range(k)):
            occupancy = Occupancy()
            for j, obj in enumerate(current):
                if j != i:
                    occupancy.add(obj)
            t = targets[i]
            pose = sample_pose(draw.rng, occupancy, t.size, targets)
            current[i] = ObjectSpec(t.key, t.shape, t.texture, TablePose(pose.x, pose.y, t.pose.z, pose.yaw), t.size)
        draw.objects = list(current)
        draw.occupancy = Occupancy()
        for obj in [*current, *targets]:
            draw.occupancy.add(obj)
        return targets, current

    def distractor(self, draw: Draw, targets: list[ObjectSpec], starts: list[ObjectSpec]) -> list[ObjectSpec]:
        """With one dragged object: a distractor of an unused shape, on a target half of the time."""
        if len(targets) != 1:
            return []
        p = draw.pools
        shape = draw.other(p.dragged_shapes, [t.shape for t in targets])
        texture = draw.choice(p.dragged_textures)
        if draw.rng.random() < 0.5:
            t = draw.choice(targets)
            return [draw.add("distractor", shape, texture, pose=TablePose(t.pose.x, t.pose.y, rest_z(shape) + 0.002,
                                                                     t.pose.yaw))]
        return [draw.add("distractor", shape, texture, avoid=targets)]

    def extra_goals(self, draw: Draw, targets: list[ObjectSpec], starts: list[ObjectSpec],
                    distractors: list[ObjectSpec]) -> list[Goal]:
        """An oracle-only goal that clears a distractor sitting on a target (first, before the rest)."""
        out = []
        for d in distractors:
            if any(conflicts(d.pose, d.size, [t]) for t in targets):
                free = draw.random_pose(d.size, [*targets, *starts])
                out.append(Goal(d.key, (Target(free.x, free.y),), eps=0.05, oracle_only=True))
        return out
