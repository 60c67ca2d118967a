"""Describers: turn prompt images, frames and scenes into object descriptions."""

from __future__ import annotations

from typing import TYPE_CHECKING

from nlap_local.core.registry import LazyRegistry
from nlap_local.perception.description import (
    SPACE_HEIGHT,
    SPACE_WIDTH,
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)

if TYPE_CHECKING:
    from nlap_local.perception.base import Describer
    from nlap_local.tasks.episode import Episode

_P = "nlap_local.perception."
DESCRIBERS = LazyRegistry("describer", {
    "ground_truth": _P + "ground_truth:GroundTruth",
    "noisy": _P + "noisy:Noisy",
}, aliases={"gt": "ground_truth", "mock": "ground_truth"})

__all__ = ["DESCRIBERS", "SPACE_HEIGHT", "SPACE_WIDTH", "EpisodeDescription", "Extent", "ImageDescription",
           "ObjectDescription", "Point", "describe", "describer"]


def describer(name: str = "ground_truth", **options: object) -> Describer:
    """The describer registered as `name`, configured with `options` (strings are converted)."""
    from nlap_local.perception.base import from_options

    canonical = DESCRIBERS.canonical(name)
    cls: type[Describer] = DESCRIBERS.load(canonical)
    return from_options(cls, canonical, options)


def describe(episode: Episode, describer: str = "ground_truth", *, seed: int | None = None,
             **options: object) -> EpisodeDescription:
    """Describe a built episode as the planner will read it.

    `seed` feeds the describer's own randomness (the noisy describer's errors); None uses the episode's
    seed. The order scene objects are listed in always comes from the episode's seed alone.
    """
    chosen = _make(describer, options)
    return chosen.describe(episode, episode.spec.seed if seed is None else seed)


def _make(name: str, options: dict[str, object]) -> Describer:
    return describer(name, **options)
