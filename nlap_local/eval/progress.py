"""The live sweep bar on stderr: episodes done / total, running success rate, tokens/s and ETA."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import Any

from nlap_local.eval.estimate import BASELINE, Key, Pacer, Plan, clock, key_of


class Tally:
    """Running counts over the records finished in this session (resumed ones count toward done only), and
    the ETA of the rest at `pacer`'s paces, which take in each finished record."""

    def __init__(self, total: int, done: int, todo: Mapping[Key, int], pacer: Pacer) -> None:
        self.total, self.done, self.resumed = total, done, done
        self.pacer = pacer
        self.todo = dict(todo)
        self.successes = self.finished = 0
        self.tokens = 0
        self.llm_seconds = 0.0
        self.started = time.perf_counter()
        self.count: dict[str, int] = {}
        self.wins: dict[str, int] = {}

    def add(self, record: Mapping[str, Any]) -> None:
        key = key_of(record["model"], record["condition"])
        kind = "baseline" if key == BASELINE else "model"
        self.done += 1
        self.finished += 1
        self.todo[key] = max(0, self.todo.get(key, 0) - 1)
        self.pacer.add(record)
        self.count[kind] = self.count.get(kind, 0) + 1
        self.wins[kind] = self.wins.get(kind, 0) + bool(record.get("success"))
        self.successes += bool(record.get("success"))
        seconds = record.get("seconds") or {}
        if record.get("completion_tokens") and (seconds.get("prefill", 0) + seconds.get("decode", 0)) > 0:
            self.tokens += int(record["completion_tokens"])
            share = 1 / self.pacer.overlap(key)
            self.llm_seconds += share * (float(seconds.get("prefill", 0)) + float(seconds.get("decode", 0)))

    @property
    def success_rate(self) -> float:
        return self.successes / self.finished if self.finished else 0.0

    @property
    def tokens_per_second(self) -> float:
        """Completion tokens per second of model time (prefill + decode)."""
        return self.tokens / self.llm_seconds if self.llm_seconds else 0.0

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def success_text(self) -> str:
        """Success so far per kind of episode: "model 12 % of 25, baseline 98 % of 60"."""
        parts = [f"{kind} {100 * self.wins[kind] / n:.0f} % of {n}" for kind, n in sorted(self.count.items()) if n]
        return ", ".join(parts) or "-"

    def plan(self) -> Plan:
        return Plan(self.total, self.done, {k: n for k, n in self.todo.items() if n},
                    {k: self.pacer.pace(k) for k, n in self.todo.items() if n}, self.pacer.parallel,
                    self.pacer.workers)

    def eta(self) -> float | None:
        """Seconds left; None while some episodes left have no pace at all."""
        return self.plan().seconds

    def eta_text(self) -> str:
        """The ETA, marked while any of it rests on earlier measurements rather than this run's episodes."""
        plan = self.plan()
        if plan.seconds is None:
            return "?"
        earlier = any(p is not None and not p.this_run for p in plan.paces.values())
        return clock(plan.seconds) + (" (earlier measurements)" if earlier else "")

    def line(self) -> str:
        return (f"{self.done}/{self.total} episodes; success {self.success_text()}; "
                f"{self.tokens_per_second:.1f} tok/s; ETA {self.eta_text()}")


class SweepBar:
    """A rich bar when stderr is a terminal, else one plain line every `every` seconds (logs stay readable)."""

    def __init__(self, tally: Tally, enabled: bool = True, every: float = 10.0) -> None:
        self.tally, self.enabled, self.every = tally, enabled, every
        self._progress: Any = None
        self._task: Any = None
        self._last = 0.0

    def __enter__(self) -> SweepBar:
        if self.enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            self._progress = Progress(TextColumn("eval"), BarColumn(bar_width=20), MofNCompleteColumn(),
                                      TextColumn("{task.fields[info]}"), console=Console(file=sys.stderr))
            self._progress.start()
            self._task = self._progress.add_task("eval", total=self.tally.total, completed=self.tally.done,
                                                 info="")
        return self

    def update(self, record: Mapping[str, Any]) -> None:
        self.tally.add(record)
        if self._progress is not None:
            t = self.tally
            info = f"ETA {t.eta_text()}  {t.tokens_per_second:.1f} tok/s  success {t.success_text()}"
            self._progress.update(self._task, completed=t.done, info=info)
        elif self.enabled and (time.perf_counter() - self._last >= self.every or self.tally.done == self.tally.total):
            self._last = time.perf_counter()
            print(f"eval: {self.tally.line()}", file=sys.stderr, flush=True)

    def note(self, message: str) -> None:
        """A line above the bar; shown without a bar too (--quiet): notes say what happened to the records."""
        if self._progress is not None:
            self._progress.console.print(message, markup=False, highlight=False)
        else:
            print(message, file=sys.stderr, flush=True)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()

