"""The original VIMA-Bench as an episode source (env.source.EpisodeSource): `--bench vimabench`."""

from __future__ import annotations

import atexit
import hashlib
from collections.abc import Mapping
from functools import cached_property
from typing import Any

from nlap_local.core.errors import UnknownNameError
from nlap_local.env.source import OpenEpisode, OracleEpisode
from nlap_local.env.view import TaskFacts
from nlap_local.vimabench.client import WORKER, Worker
from nlap_local.vimabench.episode import VIMABENCH, VimaPrivileged, VimaView, check_vocabulary

LEVELS = ("L1", "L2", "L3", "L4")  # the original's placement, combinatorial, novel-object and novel-task partitions


class WorkerPool:
    """Workers of the original, one per episode in flight (the original runs one environment per process);
    an episode's worker goes back to the pool when it closes, and a dead one is replaced."""

    def __init__(self) -> None:
        self._idle: list[Worker] = []
        self._all: list[Worker] = []
        atexit.register(self.close)

    def take(self) -> Worker:
        while self._idle:
            worker = self._idle.pop()
            if worker.alive:
                return worker
        worker = Worker()
        self._all.append(worker)
        return worker

    def give(self, worker: Worker) -> None:
        if worker.alive:
            self._idle.append(worker)

    def close(self) -> None:
        for worker in self._all:
            worker.close()
        self._all.clear()
        self._idle.clear()


class VimaBench:
    """Episodes made by the original VIMA-Bench (its test partitions, its seeds), judged by its own checks."""

    name = VIMABENCH

    def __init__(self) -> None:
        self._pool = WorkerPool()

    @cached_property
    def _partitions(self) -> dict[str, list[str]]:
        worker = self._pool.take()
        try:
            partitions: dict[str, list[str]] = worker.call("partitions")
            self._source = worker.source
        finally:
            self._pool.give(worker)
        return partitions

    def task_ids(self) -> tuple[str, ...]:
        from nlap_local.tasks import TASK_IDS

        have = {task for tasks in self._partitions.values() for task in tasks}
        return tuple(task for task in TASK_IDS if task in have)

    def canonical(self, name: str) -> str:
        from nlap_local.tasks import canonical

        task = canonical(name)
        if task not in self.task_ids():
            raise UnknownNameError(f"The original VIMA-Bench has no task '{task}'.")
        return task

    def levels(self, task: str) -> tuple[str, ...]:
        return tuple(level for level in LEVELS if task in self._partitions.get(level, ()))

    def facts(self, task: str) -> TaskFacts:
        """The task's public facts, the kit's (the same task ids); the view corrects the primitive and the step
        budget to what the original reports for each episode."""
        from nlap_local.tasks import get_task

        return get_task(task).facts

    def open(self, task: str, level: str, seed: int) -> OpenEpisode:
        from nlap_local.sim.vocab import EXTRA_TEXTURES, SHAPES, TEXTURES

        worker = self._pool.take()
        try:
            opened = worker.call("open", task=task, level=level, seed=seed)
            check_vocabulary(opened, SHAPES.__contains__, lambda t: t in TEXTURES or t in EXTRA_TEXTURES)
            view = VimaView(worker, task, level, seed, self.facts(task), opened)
            privileged = VimaPrivileged(worker, opened)
        except BaseException:
            self._release(worker)
            raise
        return OpenEpisode(view, privileged, lambda: self._release(worker))

    def _release(self, worker: Worker) -> None:
        if worker.alive:
            worker.call("close")
        self._pool.give(worker)

    def run_oracle(self, task: str, level: str, seed: int) -> OracleEpisode:
        worker = self._pool.take()
        try:
            done = worker.call("oracle", task=task, level=level, seed=seed)
        finally:
            self._pool.give(worker)
        return OracleEpisode(task, level, seed, done["success"], done["steps"], done["reason"])

    def settings(self, task: str) -> Mapping[str, Any]:
        """Which original (the sha256 of its sources) and which worker (of its code) made the episodes."""
        self._partitions  # noqa: B018  starts a worker once, which reports the source's hash
        return {"bench_source": self._source, "bench_worker": hashlib.sha256(WORKER.read_bytes()).hexdigest()[:16]}
