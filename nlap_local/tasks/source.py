"""The kit's own bench: the 17 re-created VIMA-Bench tasks as an episode source (env.source.EpisodeSource)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from nlap_local.env.source import OpenEpisode, OracleEpisode
from nlap_local.env.view import TaskFacts
from nlap_local.tasks.views import KIT


class KitBench:
    """Episodes sampled from a seed, built in the kit's PyBullet world, judged by the kit's task code."""

    name = KIT

    def task_ids(self) -> tuple[str, ...]:
        from nlap_local.tasks import TASK_IDS

        return TASK_IDS

    def canonical(self, name: str) -> str:
        from nlap_local.tasks import canonical

        return canonical(name)

    def levels(self, task: str) -> tuple[str, ...]:
        from nlap_local.tasks import get_task

        return get_task(task).levels

    def facts(self, task: str) -> TaskFacts:
        from nlap_local.tasks import get_task

        return get_task(task).facts

    def open(self, task: str, level: str, seed: int) -> OpenEpisode:
        from nlap_local.tasks import get_task
        from nlap_local.tasks.views import open_episode

        chosen = get_task(task)
        return open_episode(chosen, chosen.build(chosen.sample(seed, level)))

    def run_oracle(self, task: str, level: str, seed: int) -> OracleEpisode:
        from nlap_local.tasks.oracle_run import run_episode

        return run_episode(task, level, seed)

    def settings(self, task: str) -> Mapping[str, Any]:
        """The task's declared version and the hash of the code that samples and judges its episodes."""
        from nlap_local.tasks import TASKS, get_task
        from nlap_local.tasks.version import code_hash

        return {"task_version": get_task(task).version, "task_code": code_hash(TASKS[task].partition(":")[0])}
