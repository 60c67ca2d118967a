"""The live sweep bar on stderr: episodes done / total, running success rate, tokens/s and ETA."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import Any


class Tally:
    """Running counts over the records finished in this session (resumed ones count toward done only)."""

    def __init__(self, total: int, done: int, todo_by_kind: Mapping[str, int] | None = None,
                 parallel: int = 1) -> None:
        self.total, self.done, self.resumed = total, done, done
        # K model episodes in flight: each record's seconds are its own time in flight, K of them overlap
        self.parallel = parallel
        self.successes = self.finished = 0
        self.tokens = 0
        self.llm_seconds = 0.0
        self.started = time.perf_counter()
        # "model" and "baseline" episodes differ by 100x in cost: the ETA paces each kind on its own
        self.todo = dict(todo_by_kind or {"episode": total - done})
        self.spent: dict[str, float] = {}
        self.count: dict[str, int] = {}
        self.wins: dict[str, int] = {}

    def add(self, record: Mapping[str, Any], kind: str = "episode") -> None:
        self.done += 1
        self.finished += 1
        self.todo[kind] = max(0, self.todo.get(kind, 0) - 1)
        share = 1 / self.parallel if kind == "model" else 1.0
        self.spent[kind] = self.spent.get(kind, 0.0) + share * float((record.get("seconds") or {}).get("total", 0.0))
        self.count[kind] = self.count.get(kind, 0) + 1
        self.wins[kind] = self.wins.get(kind, 0) + bool(record.get("success"))
        self.successes += bool(record.get("success"))
        seconds = record.get("seconds") or {}
        if record.get("completion_tokens") and (seconds.get("prefill", 0) + seconds.get("decode", 0)) > 0:
            self.tokens += int(record["completion_tokens"])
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

    def eta(self) -> float | None:
        """Seconds left at this session's pace per kind of episode; None while a kind left has no pace yet."""
        left = 0.0
        for kind, todo in self.todo.items():
            if todo and not self.count.get(kind):
                return None
            if todo:
                left += self.spent[kind] / self.count[kind] * todo
        return left

    def line(self) -> str:
        eta = self.eta()
        return (f"{self.done}/{self.total} episodes; success {self.success_text()}; "
                f"{self.tokens_per_second:.1f} tok/s; ETA {_clock(eta) if eta is not None else '?'}")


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

    def update(self, record: Mapping[str, Any], kind: str = "episode") -> None:
        self.tally.add(record, kind)
        if self._progress is not None:
            t = self.tally
            eta = t.eta()
            info = (f"ETA {_clock(eta) if eta is not None else '?'}  {t.tokens_per_second:.1f} tok/s  "
                    f"success {t.success_text()}")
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


def _clock(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"
