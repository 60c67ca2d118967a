"""Run the privileged oracle over many seeds and tally success per task and level."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from nlap_local.env.source import OracleEpisode
from nlap_local.tasks import TASK_IDS, canonical, get_task, tasks_at
from nlap_local.tasks.placement import SamplingError
from nlap_local.tasks.pools import check_level


@dataclass
class OracleTally:
    """Success counts of one task at one level."""

    task: str
    level: str
    episodes: int = 0
    successes: int = 0
    reasons: Counter[str] = field(default_factory=Counter)
    failed_seeds: list[int] = field(default_factory=list)

    @property
    def rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0

    def add(self, episode: OracleEpisode) -> None:
        self.episodes += 1
        if episode.success:
            self.successes += 1
        else:
            self.reasons[episode.reason] += 1
            self.failed_seeds.append(episode.seed)


def run_episode(task_id: str, level: str, seed: int) -> OracleEpisode:
    """Sample, build and solve one episode with the oracle."""
    task = get_task(task_id)
    try:
        spec = task.sample(seed, level)
    except SamplingError as exc:
        return OracleEpisode(task_id, level, seed, False, 0, f"no episode: {exc}")
    with task.build(spec) as episode:
        if episode.result.done:
            return OracleEpisode(task_id, level, seed, False, 0, f"done at build: {episode.result.reason}")
        episode.run_oracle()
        result = episode.result
        reason = result.reason if result.done else f"oracle gave up: {result.reason}"
        return OracleEpisode(task_id, level, seed, result.success, result.step, reason)


def plan(tasks: Sequence[str] | None, levels: Sequence[str]) -> list[tuple[str, str]]:
    """The (task, level) pairs to run: every chosen task at every chosen level where it exists.

    With all tasks, pairs that do not exist are skipped; a task named explicitly that exists at none
    of the chosen levels is an error.
    """
    at = {level: tasks_at(level) for level in levels}
    ids = list(TASK_IDS) if tasks is None else [canonical(t) for t in tasks]
    if tasks is not None:
        for task in ids:
            if not any(task in at[lv] for lv in levels):
                check_level(task, levels[0], get_task(task).levels)
    return [(t, lv) for lv in levels for t in ids if t in at[lv]]


def run_table(pairs: Iterable[tuple[str, str]], seeds: Sequence[int],
              on_episode: Callable[[OracleEpisode], None] | None = None,
              run: Callable[[str, str, int], OracleEpisode] = run_episode) -> list[OracleTally]:
    """Run the oracle (the kit's, or `run`: another bench's) on every pair for every seed."""
    out = []
    for task, level in pairs:
        tally = OracleTally(task, level)
        for seed in seeds:
            episode = run(task, level, seed)
            tally.add(episode)
            if on_episode:
                on_episode(episode)
        out.append(tally)
    return out
