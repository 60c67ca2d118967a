"""`nlap compare RUN...`: a leaderboard of models: success per level, CoT gain with its interval, invalid outputs, speed."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nlap_local.core.errors import NlapError
from nlap_local.eval.aggregate import Column, Results, aggregate
from nlap_local.eval.benches import KIT, on_bench
from nlap_local.eval.report import percent
from nlap_local.eval.stats import newcombe_difference
from nlap_local.eval.store import cell_key, record_schema
from nlap_local.eval.sweep import BASELINES
from nlap_local.eval.table import Table


def merged_records(run_dirs: Sequence[Path]) -> list[dict[str, Any]]:
    """The records of every run, the first one of each cell kept (runs sharing cells are not double counted).
    Records of different schemas are refused: their fields do not mean the same (see `mixing`)."""
    from nlap_local.eval.report import load_results

    seen: set[tuple[str, ...]] = set()
    out = []
    for run_dir in run_dirs:
        for record in load_results(run_dir)[1]:
            key = cell_key(record)
            if key not in seen:
                seen.add(key)
                out.append({**record, "_run": run_dir.name})
    schemas = sorted({record_schema(r) for r in out})
    if len(schemas) > 1:
        runs = {s: sorted({r["_run"] for r in out if record_schema(r) == s}) for s in schemas}
        raise NlapError("These runs hold records of different schemas ("
                        + "; ".join(f"schema {s}: {', '.join(names)}" for s, names in runs.items())
                        + "), which do not record the same things.",
                        hint="Compare runs of one schema, or re-run the older ones with this version of the kit.")
    return out


def task_code(record: dict[str, Any]) -> str:
    """What ran the task: the kit's task version and code hash, or another bench's source hash (its tasks are
    its own code, with no kit version)."""
    if record.get("bench", KIT) == KIT:
        return f"v{record.get('task_version')} code {record.get('task_code', '?')}"
    return f"source {str((record.get('settings') or {}).get('bench_source', '?'))[:12]}"


def mixing(records: Sequence[dict[str, Any]]) -> list[str]:
    """What differs between the records beside the cells' own settings: a task's version or code (on each
    bench), or the versions of the inference, grammar and simulation libraries. Each line names the runs."""
    notes = []
    by_task: dict[str, dict[str, set[str]]] = {}
    for r in records:
        task = on_bench(r["task"], r.get("bench", KIT))
        by_task.setdefault(task, {}).setdefault(task_code(r), set()).add(str(r.get("_run", "?")))
    for task, versions in sorted(by_task.items()):
        if len(versions) > 1:
            notes.append(f"{task}: records of " + " and ".join(
                f"{v} ({', '.join(sorted(runs))})" for v, runs in sorted(versions.items())))
    by_packages: dict[str, set[str]] = {}
    for r in records:
        if r.get("model") in BASELINES:
            continue
        text = ", ".join(f"{k} {v}" for k, v in sorted((r.get("packages") or {}).items())) or "(not recorded)"
        by_packages.setdefault(text, set()).add(str(r.get("_run", "?")))
    if len(by_packages) > 1:
        notes.append("model records ran with different packages: " + "; ".join(
            f"{text} ({', '.join(sorted(runs))})" for text, runs in sorted(by_packages.items())))
    return notes


def level_means(results: Results, column: Column, levels: Sequence[str]) -> list[float | None]:
    """Per level: the paper's average (mean of per-task rates) over the tasks this column ran there."""
    out = []
    for level in levels:
        pairs = [p for p in results.pairs() if p[1] == level]
        out.append(results.average(pairs, column)[0])
    return out


def difference(results: Results, column: Column, other_condition: str) -> str:
    """`column`'s success minus `other_condition`'s for the same model and describer, pooled episodes, in points
    with Newcombe's 95 % interval ("" when that column did not run)."""
    return versus(results, column, Column(column.model, other_condition, column.describer, column.bench))


def versus(results: Results, column: Column, other: Column) -> str:
    """`column`'s success minus `other`'s, pooled episodes, in points with Newcombe's 95 % interval ("" when
    `other` did not run)."""
    if other not in results.columns:
        return ""
    a, b = results.columns[column], results.columns[other]
    d, low, high = newcombe_difference(a.successes, a.n, b.successes, b.n)
    return f"{100 * d:+.0f} [{100 * low:+.0f}, {100 * high:+.0f}]"


def cot_gain(results: Results, column: Column) -> str:
    """On a cot row: cot minus no_cot."""
    return difference(results, column, "no_cot") if column.condition == "cot" else ""


CAP_PREFIX = "cap-"  # a code-as-policies condition is its NLaP counterpart's name behind this prefix


def cap_gain(results: Results, column: Column) -> str:
    """On a code-as-policies row (`cap-cot`, ours): it minus its NLaP counterpart (`cot`)."""
    if not column.condition.startswith(CAP_PREFIX):
        return ""
    return difference(results, column, column.condition[len(CAP_PREFIX):])


def bench_gain(results: Results, column: Column) -> str:
    """On a row of another bench (the original VIMA-Bench): it minus the same column on the kit's re-creation."""
    if column.bench == KIT:
        return ""
    return versus(results, column, Column(column.model, column.condition, column.describer, KIT))


CLOSED_MODIFIER = "closed"


def closed_gain(results: Results, column: Column) -> str:
    """On a closed-loop row (`cot+anchored+closed`, ours): it minus the same condition in open loop
    (`cot+anchored`)."""
    base, *modifiers = column.condition.split("+")
    if CLOSED_MODIFIER not in modifiers:
        return ""
    return difference(results, column, "+".join([base, *(m for m in modifiers if m != CLOSED_MODIFIER)]))


def leaderboard(records: Sequence[dict[str, Any]]) -> Table:
    """One row per model x condition, best overall first."""
    results = aggregate(records)
    levels = sorted({lv for _, lv in results.pairs()})
    benches = any(column.bench != KIT for column in results.columns)
    rows = []
    for column in results.column_list():
        s = results.columns[column]
        means = level_means(results, column, levels)
        known = [m for m in means if m is not None]
        overall = sum(known) / len(known) if known else 0.0
        gains = (cot_gain(results, column), cap_gain(results, column), closed_gain(results, column),
                 *((bench_gain(results, column),) if benches else ()))
        rows.append((overall, (column.label, *("-" if m is None else percent(m) for m in means), percent(overall),
                               *gains, str(s.n), f"{percent(s.invalid_rate)} %",
                               f"{s.tokens_per_second:.1f}" if s.llm_seconds else "-",
                               f"{s.episodes_per_hour:.0f}" if s.wall_seconds else "-", f"{s.mean(s.seconds):.2f}")))
    rows.sort(key=lambda r: -r[0])
    header = ("model / condition", *(f"{lv} %" for lv in levels), "mean %", "CoT gain (pts, 95 %)",
              "CaP - NLaP (pts, 95 %)", "closed - open (pts, 95 %)",
              *(("other bench - kit (pts, 95 %)",) if benches else ()), "episodes",
              "invalid output", "tokens/s (one episode)", "episodes/h", "s/episode")
    note = ("Per level: the unweighted mean of per-task success rates (the paper's average). CoT gain: cot "
            "minus no_cot over all episodes of the model, with Newcombe's hybrid score interval. CaP - NLaP: a "
            "code-as-policies condition (ours) minus its NLaP counterpart (cap-cot minus cot), likewise. closed - open: "
            "a closed-loop condition (ours) minus the same condition in open loop (cot+closed minus cot), likewise. "
            "episodes/h: episodes over the column's share of wall time (episodes in flight together share it).")
    if benches:
        note += (" other bench - kit: a column on another bench (the original VIMA-Bench) minus the same model, "
                 "condition and describer on the kit's re-creation, likewise (different episodes: seeds sample "
                 "each bench's own).")
    flags = mixing(records)
    if flags:
        note += " Mixed records, compare with care: " + " | ".join(flags)
    return Table("Leaderboard", header, tuple(r[1] for r in rows), note)
