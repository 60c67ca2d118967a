"""Tests that build a kit episode themselves describe it through the agent/benchmark line, as the kit does."""

from __future__ import annotations

from typing import TYPE_CHECKING

from nlap_local.perception import describe
from nlap_local.tasks.views import open_episode

if TYPE_CHECKING:
    from nlap_local.env.source import OpenEpisode
    from nlap_local.perception.description import EpisodeDescription
    from nlap_local.tasks.base import Task
    from nlap_local.tasks.episode import Episode


def sides(task: Task, episode: Episode) -> OpenEpisode:
    """The view and the privileged side of an episode the caller built (and closes)."""
    return open_episode(task, episode)


def described(task: Task, episode: Episode, describer: str = "ground_truth", *, seed: int | None = None,
              **options: object) -> EpisodeDescription:
    """`describe` of a built episode's view, handed its privileged side where the describer needs it."""
    opened = sides(task, episode)
    return describe(opened.view, describer, privileged=opened.privileged, seed=seed, **options)
