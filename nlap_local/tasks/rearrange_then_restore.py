"""Task 05: rearrange to a goal scene, then put everything back where it started."""

from __future__ import annotations

from nlap_local.tasks.base import Draw
from nlap_local.tasks.rearrange import Rearrange
from nlap_local.tasks.spec import Goal, ObjectSpec, Target


class RearrangeThenRestore(Rearrange):
    """Visual goal reaching, then restoring.

    Description: rearrange as in the scene image, then restore the starting setup.
    Randomizations: as rearrange; the restore goals are listed in random order.
    Success conditions: all rearrange goals, then every dragged object back within 0.1 m of its start;
        then the distractor rule over all goals (rearrange targets and start poses), which fails an
        episode whose conflicting distractor was put back on the target it started on (spec 9.11).
        Failure also: a goal object leaving the workspace.
    Prompt: "Rearrange objects to this setup {scene} and then restore."
    """

    id = "rearrange_then_restore"
    number = 5
    title = "Visual Goal Reaching (then restore)"
    version = 1
    oracle_max_steps = 8
    template = "Rearrange objects to this setup {scene} and then restore."

    def extra_goals(self, draw: Draw, targets: list[ObjectSpec], starts: list[ObjectSpec],
                    distractors: list[ObjectSpec]) -> list[Goal]:
        clear = super().extra_goals(draw, targets, starts, distractors)
        order = draw.rng.permutation(len(starts))
        restore = [Goal(starts[i].key, (Target(of=starts[i].key),), eps=0.1, phase=1) for i in order]
        # No oracle-only "return the distractor" goal: with quirk 9.11 matched it would fail the episode.
        return [*restore, *clear]
