"""Task 11: stack the objects in the order the three frames show."""

from __future__ import annotations

from nlap_local.tasks.base import Draw, Task
from nlap_local.tasks.placement import sample_size
from nlap_local.tasks.pools import ALL_TEXTURES, DRAGGED_19, ONE_POOL_TRAINING_TEXTURES, Pools
from nlap_local.tasks.prompt import fill, resting, scene_image
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, TablePose, Target

STACKS = ((0.5, -0.25), (0.5, 0.0), (0.5, 0.25))
Stacks = tuple[tuple[int, ...], ...]


def sequences(start: Stacks, moves: int) -> list[list[tuple[int, int]]]:
    """Every legal sequence of `moves` moves (top of stack i onto stack j != i), breadth first."""
    frontier: list[tuple[Stacks, list[tuple[int, int]]]] = [(start, [])]
    for _ in range(moves):
        frontier = [(apply(s, i, j), [*seq, (i, j)]) for s, seq in frontier
                    for i in range(len(s)) if s[i] for j in range(len(s)) if j != i]
    return [seq for _, seq in frontier]


def apply(stacks: Stacks, i: int, j: int) -> Stacks:
    """The stacks after moving the top of i onto j."""
    out = [list(s) for s in stacks]
    out[j].append(out[i].pop())
    return tuple(tuple(s) for s in out)


class FollowOrder(Task):
    """One-shot imitation of a stacking order.

    Description: three same-shaped objects stand in a line; the frames show two stacking moves to copy.
    Randomizations: the shape and size (shared), three distinct textures; the two-move sequence, uniform
        over all legal sequences; a distractor of another shape at a random pose.
    Success conditions: each move's object within 0.1 m of its destination stack, in order. Failure: a
        step that does not complete the next move, a goal object leaving the workspace.
    Prompt: "Stack objects in this order {frame_0} {frame_1} {frame_2}."
    """

    id = "follow_order"
    number = 11
    title = "One-shot Imitation (order)"
    version = 1
    oracle_max_steps = 4
    template = "Stack objects in this order {frame_0} {frame_1} {frame_2}."
    distractor_check = "none"
    must_progress = True
    default_pools = Pools(DRAGGED_19, (), ALL_TEXTURES)
    training_textures = ONE_POOL_TRAINING_TEXTURES

    def generate(self, draw: Draw, seed: int) -> EpisodeSpec:
        p = draw.pools
        shape = draw.choice(p.dragged_shapes)
        size = sample_size(draw.rng, shape)
        textures = draw.sample(p.dragged_textures, 3)
        objs = [resting(ObjectSpec(f"object_{i + 1}", shape, textures[i], TablePose(x, y), size))
                for i, (x, y) in enumerate(STACKS)]
        for obj in objs:
            draw.add(obj.key, obj.shape, obj.texture, pose=obj.pose, size=size)
        draw.add("distractor", draw.other(p.dragged_shapes, [shape]), draw.choice(p.dragged_textures))
        stacks: Stacks = ((0,), (1,), (2,))
        options = sequences(stacks, 2)
        moves = options[int(draw.rng.integers(len(options)))]
        frames = [scene_image("frame_0", self.frame(objs, stacks))]
        goals = []
        for k, (i, j) in enumerate(moves):
            moved = stacks[i][-1]
            stacks = apply(stacks, i, j)
            frames.append(scene_image(f"frame_{k + 1}", self.frame(objs, stacks)))
            goals.append(Goal(objs[moved].key, (Target(*STACKS[j]),), eps=0.1, phase=k))
        prompt = fill(self.template, {}, frames)
        return self.episode(draw, seed, prompt, goals, moves=tuple(moves))

    def frame(self, objs: list[ObjectSpec], stacks: Stacks) -> list[ObjectSpec]:
        """The three objects drawn at their stack positions and heights."""
        out = []
        for s, stack in enumerate(stacks):
            for level, index in enumerate(stack):
                out.append(resting(objs[index], x=STACKS[s][0], y=STACKS[s][1], level=level))
        return sorted(out, key=lambda o: o.key)
