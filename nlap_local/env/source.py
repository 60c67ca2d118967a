"""Episode sources (benches): where a sweep's episodes come from, opened as an agent's view and privileged access."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Protocol

from nlap_local.env.privileged import Privileged
from nlap_local.env.view import EpisodeView, TaskFacts


@dataclass(frozen=True)
class OracleEpisode:
    """One rollout of a bench's own oracle: its outcome, the steps it took and why it ended."""

    task: str
    level: str
    seed: int
    success: bool
    steps: int
    reason: str


@dataclass(frozen=True, eq=False)
class OpenEpisode:
    """An episode a bench opened: the agent's view, the benchmark's privileged side (None: the bench has
    none) and what closes it. A context manager."""

    view: EpisodeView
    privileged: Privileged | None
    closer: Callable[[], None] = field(repr=False)

    def close(self) -> None:
        self.closer()

    def __enter__(self) -> OpenEpisode:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class EpisodeSource(Protocol):
    """A bench: its tasks, their facts and levels, episodes by (task, level, seed), and its own oracle."""

    name: str

    def task_ids(self) -> tuple[str, ...]:
        """Every task of the bench, in its order."""
        ...

    def canonical(self, name: str) -> str:
        """The task id for a name (aliases, numbers); an unknown name raises UnknownNameError."""
        ...

    def levels(self, task: str) -> tuple[str, ...]:
        """The levels `task` is evaluated at."""
        ...

    def facts(self, task: str) -> TaskFacts:
        """What an agent may know of `task`."""
        ...

    def open(self, task: str, level: str, seed: int) -> OpenEpisode:
        """The episode of `task` at `level` for `seed`, built and ready for its first action."""
        ...

    def run_oracle(self, task: str, level: str, seed: int) -> OracleEpisode:
        """The bench's own oracle on that episode."""
        ...

    def settings(self, task: str) -> Mapping[str, Any]:
        """What decides an episode of `task` besides its seed (versions, code hashes), for fingerprints."""
        ...
