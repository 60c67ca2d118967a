"""Records -> per-task, per-column statistics (success with Wilson intervals, invalid outputs, tokens, speed)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from nlap_local.eval.benches import KIT, on_bench
from nlap_local.eval.stats import mean_of_rates, wilson_interval
from nlap_local.eval.sweep import BASELINES, NO_CONDITION

CONDITION_ORDER = ("cot", "no_cot", "zero_shot")


@dataclass(frozen=True)
class Column:
    """One result column of a report: a model under one condition (baselines have none) and a describer, on
    one bench (the kit's re-creation unless another is named)."""

    model: str
    condition: str
    describer: str
    bench: str = KIT

    @property
    def label(self) -> str:
        # a condition with our modes is not the paper's protocol: every column says so
        ours = " (ours)" if is_ours(self.condition) else ""
        from nlap_local.backends.modelref import display_name

        model = display_name(self.model)  # a file's name, a server model's name: not a 200-character path
        name = model if self.condition == NO_CONDITION else f"{model} {self.condition}{ours}"
        name = name if self.describer == "ground_truth" else f"{name} [{self.describer}]"
        return on_bench(name, self.bench)

    def sort_key(self) -> tuple[int, str, int, str, int, str]:
        rank = CONDITION_ORDER.index(self.condition) if self.condition in CONDITION_ORDER else len(CONDITION_ORDER)
        return (int(self.model in BASELINES), self.model, rank, self.condition + self.describer,
                int(self.bench != KIT), self.bench)


@dataclass
class Stats:
    """Counts of one group of records (a task at a level in one column, or a whole column)."""

    n: int = 0
    successes: int = 0
    invalid: int = 0  # episodes whose output held no valid plan
    # successes reached before the plan's last action: success is checked after every step, so a plan that
    # cycles through the few destinations a grammar allows can succeed by enumeration (docs/results.md, "Our modes")
    early_successes: int = 0
    reasons: Counter[str] = field(default_factory=Counter)
    prompt_tokens: int = 0
    completion_tokens: int = 0
    llm_seconds: float = 0.0  # prefill + decode
    seconds: float = 0.0  # whole episodes
    wall_seconds: float = 0.0  # this group's share of the sweep's wall time (`wall_shares`)

    def add(self, record: Mapping[str, Any], wall_share: float | None = None) -> None:
        self.n += 1
        self.successes += bool(record.get("success"))
        self.invalid += not record.get("valid_plan", True)
        self.early_successes += solved_early(record)
        if not record.get("success"):
            self.reasons[str(record.get("reason") or "unknown")] += 1
        self.prompt_tokens += int(record.get("prompt_tokens") or 0)
        self.completion_tokens += int(record.get("completion_tokens") or 0)
        seconds = record.get("seconds") or {}
        self.llm_seconds += float(seconds.get("prefill", 0.0)) + float(seconds.get("decode", 0.0))
        self.seconds += float(seconds.get("total", 0.0))
        self.wall_seconds += float(seconds.get("total", 0.0)) if wall_share is None else wall_share

    @property
    def rate(self) -> float:
        return self.successes / self.n if self.n else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.n)

    @property
    def invalid_rate(self) -> float:
        return self.invalid / self.n if self.n else 0.0

    @property
    def tokens_per_second(self) -> float:
        """Completion tokens over the episodes' own model time: one sequence's speed (latency at K > 1)."""
        return self.completion_tokens / self.llm_seconds if self.llm_seconds > 0 else 0.0

    @property
    def sweep_tokens_per_second(self) -> float:
        """Completion tokens over the group's share of wall time: what the sweep produced, at any K."""
        return self.completion_tokens / self.wall_seconds if self.wall_seconds > 0 else 0.0

    @property
    def episodes_per_hour(self) -> float:
        """Episodes over the group's share of wall time (throughput; episodes in flight together share it)."""
        return 3600.0 * self.n / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def mean(self, total: float) -> float:
        return total / self.n if self.n else 0.0


@dataclass
class Results:
    """Every record grouped: by (task, level, column) and by column."""

    cells: dict[tuple[str, str, Column], Stats] = field(default_factory=dict)
    columns: dict[Column, Stats] = field(default_factory=dict)

    def column_list(self) -> list[Column]:
        return sorted(self.columns, key=Column.sort_key)

    def get(self, task: str, level: str, column: Column) -> Stats | None:
        return self.cells.get((task, level, column))

    def pairs(self) -> list[tuple[str, str]]:
        """(task, level) pairs that have records, in the kit's task order."""
        from nlap_local.tasks import TASK_IDS

        found = {(t, lv) for t, lv, _ in self.cells}
        return sorted(found, key=lambda p: (TASK_IDS.index(p[0]) if p[0] in TASK_IDS else 99, p[1]))

    def average(self, rows: Sequence[tuple[str, str]], column: Column) -> tuple[float | None, int]:
        """The paper's average (unweighted mean of per-task rates) over the rows with data; and how many had."""
        rates = [s.rate for t, lv in rows if (s := self.get(t, lv, column)) is not None and s.n]
        return (mean_of_rates(rates) if rates else None, len(rates))


def aggregate(records: Iterable[Mapping[str, Any]]) -> Results:
    """Group records into Results."""
    results = Results()
    records = list(records)
    for record, share in zip(records, wall_shares(records), strict=True):
        column = Column(str(record["model"]), str(record["condition"]), str(record["describer"]),
                        str(record.get("bench") or KIT))
        key = (str(record["task"]), str(record["level"]), column)
        results.cells.setdefault(key, Stats()).add(record, share)
        results.columns.setdefault(column, Stats()).add(record, share)
    return results


def wall_shares(records: Sequence[Mapping[str, Any]]) -> list[float]:
    """Each record's share of the wall time its episode ran, split evenly among the episodes in flight with it.

    An episode ran from `finished_at` less its `seconds.total` to `finished_at`; every moment of that is
    divided among the episodes running then, so the shares of a run add up to the time something ran (the
    union of the intervals: a resumed sweep's pause counts for nothing), and at K = 1 each share is the
    episode's own seconds. A record without a finish time keeps its own seconds.
    """
    from datetime import datetime

    shares = [float((r.get("seconds") or {}).get("total", 0.0)) for r in records]
    events: list[tuple[float, int, int]] = []  # (time, 0: an end or 1: a start, so ends sort first; index)
    for index, record in enumerate(records):
        finished = record.get("finished_at")
        if not finished or shares[index] <= 0:
            continue
        try:
            end = datetime.fromisoformat(str(finished)).timestamp()
        except ValueError:
            continue
        shares[index] = 0.0
        events += [(end - float(record["seconds"]["total"]), 1, index), (end, 0, index)]
    events.sort()
    running: set[int] = set()
    last = events[0][0] if events else 0.0
    for time, kind, index in events:
        if running and time > last:
            each = (time - last) / len(running)
            for other in running:
                shares[other] += each
        last = time
        if kind == 1:
            running.add(index)
        else:
            running.discard(index)
    return shares


def solved_early(record: Mapping[str, Any]) -> bool:
    """Whether the episode succeeded before its plan's last action ran."""
    planned = len((record.get("plan") or {}).get("actions") or ())
    return bool(record.get("success")) and int(record.get("steps") or 0) < planned


def is_ours(condition: str) -> bool:
    """Whether a condition turns on a mode of ours ("+" modifiers, or a condition file that sets one)."""
    if condition == NO_CONDITION:
        return False
    if "+" in condition:
        return True
    from nlap_local.core.errors import NlapError
    from nlap_local.policy.prompts import load_condition

    try:
        return load_condition(condition).ours
    except NlapError:  # a record from a condition that no longer exists
        return False
