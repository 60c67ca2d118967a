"""Task 10: imitate the motion shown in three frames (held out, L4)."""

from __future__ import annotations

import math

from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.placement import rest_z
from nlap_local.tasks.pools import ALL_TEXTURES, DRAGGED_19, Pools
from nlap_local.tasks.prompt import fill, object_image, resting, scene_image
from nlap_local.tasks.spec import EpisodeSpec, Goal, TablePose, Target

RADIUS, CENTER = 0.19, (0.5, 0.0)
WAYPOINTS = tuple((CENTER[0] + RADIUS * math.cos(math.radians(a)), CENTER[1] + RADIUS * math.sin(math.radians(a)))
                  for a in (0, 72, 144, 216, 288))


class FollowMotion(Task):
    """One-shot video imitation.

    Description: three frames show the object hopping between way-points on a circle; do the same.
    Randomizations: dragged shape and texture; the start way-point; two moves, each to a neighbouring
        way-point in a random direction (back and forth allowed); a distractor at the centre.
    Success conditions: both way-points reached in order, within 0.1 m. Failure: any step that does not
        complete the next way-point, a goal object leaving the workspace; the distractor is not checked.
    Prompt: "Follow this motion for {dragged_obj}: {frame_0} {frame_1} {frame_2}."
    """

    id = "follow_motion"
    example_task = "rearrange_then_restore"
    number = 10
    title = "One-shot Video Imitation"
    version = 1
    oracle_max_steps = 4  # the value the evaluation's time limit uses (spec 9.9)
    template = "Follow this motion for {dragged_obj}: {frame_0} {frame_1} {frame_2}."
    distractor_check = "none"
    must_progress = True
    levels = ("L4",)
    default_pools = Pools(DRAGGED_19, (), ALL_TEXTURES)

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        path = [int(draw.rng.integers(5))]
        for _ in range(2):
            path.append((path[-1] + (1 if draw.rng.random() < 0.5 else -1)) % 5)
        x, y = WAYPOINTS[path[0]]
        shape, texture = draw.choice(p.dragged_shapes), draw.choice(p.dragged_textures)
        dragged = draw.add("dragged", shape, texture, pose=TablePose(x, y, rest_z(shape), 0.0))
        pair = (shape, texture)
        while pair == (shape, texture):
            pair = (draw.choice(p.dragged_shapes), draw.choice(p.dragged_textures))
        centre = draw.add("distractor", pair[0], pair[1], pose=TablePose(*CENTER, rest_z(pair[0]), 0.0))
        frames = [scene_image(f"frame_{i}", [resting(dragged, x=WAYPOINTS[w][0], y=WAYPOINTS[w][1]), centre])
                  for i, w in enumerate(path)]
        prompt = fill(self.template, {}, [object_image("dragged_obj", dragged), *frames])
        goals = [Goal("dragged", (Target(*WAYPOINTS[w]),), eps=0.1, phase=k) for k, w in enumerate(path[1:])]
        return self.episode(draw, seed, prompt, goals, path=tuple(path))
