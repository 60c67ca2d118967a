"""How long a sweep's episodes left will take: paced by the run's own records, else by earlier measurements."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from nlap_local.eval.sweep import BASELINES, NO_CONDITION, Cell, SweepConfig
from nlap_local.policy.execute import BACKEND_ERROR

Key = tuple[str, str]  # what paces alike: (model, condition) of a model cell, BASELINE for every baseline cell
BASELINE: Key = ("baselines", NO_CONDITION)


@dataclass(frozen=True)
class Pace:
    """Wall seconds per episode, and where the figure comes from."""

    seconds: float
    source: str
    this_run: bool  # measured on this run's own episodes (else an earlier measurement, MEASURED)


# Wall seconds per model episode with K in flight (sweep time / episodes), llama.cpp, greedy, max 1024 tokens,
# the paper's 15 tasks at its levels; each from a sweep of the kit's, listed with its command in docs/eval.md
# ("How long a sweep takes"). Only (model, K) pairs measured that way are here: a sweep on one task group
# (`nlap bench throughput`'s 16 episodes) runs faster than the protocol's mix, so it would mislead.
MEASURED: dict[tuple[str, int], Pace] = {
    ("qwen2.5-coder-0.5b-instruct-q4_k_m", 8): Pace(
        7.69, "measured 2026-12-24 on 2 cores (EPYC): make reproduce's 450 cot episodes, docs/results.md", False),
    ("qwen2.5-coder-1.5b-instruct-q4_k_m", 8): Pace(
        29.4, "measured 2026-12-22 on 2 cores (EPYC): 75 cot episodes in 36.8 min, docs/eval.md", False),
    ("smollm2-135m-instruct-q4_1", 1): Pace(
        9.45, "measured 2026-12-16 on 2 cores (Xeon): 60 cot and no_cot episodes, docs/eval.md", False),
}
# 450 baseline episodes (oracle, random, perfect-text) took 39.1 s with one worker, 19.7 s with two (docs/eval.md);
# on 2 cores more workers than two gain nothing
BASELINE_MEASURED = {1: Pace(39.1 / 450, "measured on 2 cores, 1 worker, docs/eval.md", False),
                     2: Pace(19.7 / 450, "measured on 2 cores, 2 workers, docs/eval.md", False)}


def key_of(model: str, condition: str) -> Key:
    return BASELINE if model in BASELINES else (model, condition)


class Pacer:
    """Wall seconds per episode for each key: from the run's own episodes once there are enough of them, else
    from MEASURED. K episodes in flight overlap, so a record's seconds count 1/K (a baseline's 1/workers)."""

    def __init__(self, config: SweepConfig, records: Iterable[Mapping[str, Any]] = ()) -> None:
        self.parallel, self.workers = config.parallel, config.workers
        # the figures measured llama.cpp in this process; a model server or a Ray cluster keeps its own pace
        self._measured = config.backend in (None, "llama_cpp") and config.executor == "local"
        self._models, self._conditions = set(config.models), set(config.conditions)
        self._seconds: dict[Key, float] = {}
        self._count: dict[Key, int] = {}
        for record in records:
            if self._comparable(record):
                self.add(record)

    def _comparable(self, record: Mapping[str, Any]) -> bool:
        """A record of the sweep's models at its K (a folder such as runs/modes also holds other modes' cells)."""
        if record.get("model") not in self._models:
            return False
        return record["model"] in BASELINES or (record.get("condition") in self._conditions
                                                and record.get("parallel", 1) == self.parallel)

    def overlap(self, key: Key) -> int:
        """Episodes of `key` that run at once: the baselines' worker processes, or a model's K in flight."""
        return self.workers if key == BASELINE else self.parallel

    def add(self, record: Mapping[str, Any]) -> None:
        if record.get("reason") == BACKEND_ERROR:  # it times the server's outage, not the model
            return
        key = key_of(record["model"], record["condition"])
        seconds = float((record.get("seconds") or {}).get("total", 0.0))
        self._seconds[key] = self._seconds.get(key, 0.0) + seconds / self.overlap(key)
        self._count[key] = self._count.get(key, 0) + 1

    def pace(self, key: Key) -> Pace | None:
        """The key's own episodes, then its model's in all the sweep's conditions, then MEASURED; with none of
        those, whatever few own episodes there are. The first K to finish of K started together are the
        shortest of them, so fewer than K own episodes give way to a measured figure."""
        own = [key]
        same_model = own if key == BASELINE else [k for k in self._count if k[0] == key[0]]
        samples = [(own, ""), (same_model, f" of {key[0]} in all conditions")]
        for keys, what in samples:
            if self._n(keys) >= self.overlap(key):
                return self._own(keys, what)
        measured = self._table(key)
        if measured is not None:
            return measured
        for keys, what in samples:
            if self._n(keys):
                return self._own(keys, what)
        return None

    def _n(self, keys: Sequence[Key]) -> int:
        return sum(self._count.get(k, 0) for k in keys)

    def _own(self, keys: Sequence[Key], what: str) -> Pace:
        n = self._n(keys)
        return Pace(sum(self._seconds.get(k, 0.0) for k in keys) / n, f"this run's {n} episodes{what}", True)

    def _table(self, key: Key) -> Pace | None:
        if not self._measured:
            return None
        if key == BASELINE:
            return BASELINE_MEASURED[min(self.workers, 2)]
        return MEASURED.get((key[0], self.parallel))


@dataclass(frozen=True)
class Plan:
    """What a sweep has left to run, and for how long: `todo` episodes per key at `paces`."""

    total: int
    done: int
    todo: Mapping[Key, int]
    paces: Mapping[Key, Pace | None]
    parallel: int
    workers: int

    @property
    def left(self) -> int:
        return sum(self.todo.values())

    @property
    def seconds(self) -> float | None:
        """Seconds left; None while some key has no pace at all."""
        if any(self.paces[k] is None for k in self.todo):
            return None
        return sum(n * pace.seconds for k, n in self.todo.items() if (pace := self.paces[k]) is not None)

    def lines(self) -> list[str]:
        """The summary and one line per key, each with its pace's source."""
        if not self.left:
            return [f"all {self.total} episodes of the sweep are recorded: nothing to run"]
        seconds = self.seconds
        eta = f"ETA {clock(seconds)}" if seconds is not None else "ETA unknown until some episodes without a pace finish"
        done = f" ({self.done} already done)" if self.done else ""
        lines = [f"{self.left} of {self.total} episodes to run{done}; {eta}, at these paces:"]
        for key, n in self.todo.items():
            who = (f"{n} baseline episodes ({self.workers} worker{'s' * (self.workers > 1)})" if key == BASELINE
                   else f"{n} x {key[0]} {key[1]} (K = {self.parallel})")
            pace = self.paces[key]
            lines.append(f"  {who}: " + (f"{pace.seconds:.3g} s each ({pace.source})" if pace else
                                          "no pace yet: none of this run's, none measured for this model and K"))
        return lines

    def to_dict(self) -> dict[str, Any]:
        parts = []
        for key, n in self.todo.items():
            pace = self.paces[key]
            parts.append({"model": key[0], "condition": key[1], "episodes": n,
                          "seconds_per_episode": pace.seconds if pace else None,
                          "source": pace.source if pace else None, "this_run": bool(pace and pace.this_run)})
        return {"episodes": self.total, "done": self.done, "todo": self.left, "eta_seconds": self.seconds,
                "parts": parts}


def todo_by_key(todo: Iterable[Cell]) -> dict[Key, int]:
    counts: dict[Key, int] = {}
    for cell in todo:
        key = key_of(cell.model, cell.condition)
        counts[key] = counts.get(key, 0) + 1
    return counts


def plan_for(pacer: Pacer, total: int, todo: Sequence[Cell]) -> Plan:
    """The plan of `todo`, the cells of a `total`-cell sweep not yet recorded, at `pacer`'s paces."""
    counts = todo_by_key(todo)
    return Plan(total, total - len(todo), counts, {k: pacer.pace(k) for k in counts}, pacer.parallel,
                pacer.workers)


def clock(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"
