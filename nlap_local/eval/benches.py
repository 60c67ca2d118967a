"""The episode sources a sweep can run on (benches): an explicit lazy table name -> "module:Class"."""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

from nlap_local.core.errors import UnknownNameError
from nlap_local.core.registry import LazyRegistry

if TYPE_CHECKING:
    from nlap_local.env.source import EpisodeSource

KIT = "kit"  # the kit's own re-creation of VIMA-Bench, the default
BENCHES = LazyRegistry("bench", {
    KIT: "nlap_local.tasks.source:KitBench",
    "vimabench": "nlap_local.vimabench.bench:VimaBench",  # the original, in its own environment (make vimabench)
})


def on_bench(name: str, bench: str) -> str:
    """`name` as reports write it: with its bench named when that is not the kit's re-creation."""
    return name if bench == KIT else f"{name} on {bench}"


@cache
def get_bench(name: str = KIT) -> EpisodeSource:
    """The bench registered as `name` (one instance per process); unknown names suggest the closest."""
    cls: type[EpisodeSource] = BENCHES.load(BENCHES.canonical(name))
    return cls()


def check_level(bench: EpisodeSource, task: str, level: str) -> None:
    """Raise UnknownNameError unless `task` of `bench` is evaluated at `level`."""
    have = bench.levels(task)
    if level not in have:
        raise UnknownNameError(f"Task '{task}' is not part of level {level}; it exists at {', '.join(have)}.")
