"""`nlap report RUN`: report.md (the paper's two tables beside ours, outputs and failures), results.csv, figures."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nlap_local.core.errors import NlapError
from nlap_local.eval.aggregate import Column, Results, Stats, aggregate
from nlap_local.eval.paper import (
    NOVEL_TASK,
    NOVEL_TASK_AVERAGE,
    PAPER_COLUMNS,
    PLACEMENT,
    PLACEMENT_AVERAGE,
    PaperRow,
)
from nlap_local.eval.sweep import BASELINES
from nlap_local.eval.table import Table

PLACEMENT_LEVEL, NOVEL_LEVEL = "L1", "L4"
CSV_FIELDS = ("task", "level", "model", "condition", "describer", "episodes", "successes", "success_rate",
              "ci_low", "ci_high", "early_successes", "invalid_outputs", "invalid_rate", "mean_prompt_tokens",
              "mean_completion_tokens", "tokens_per_second", "seconds_per_episode", "failure_reasons")


def load_results(run_dir: Path) -> tuple[Results, list[dict[str, Any]]]:
    """The run folder's records, aggregated; a folder without records is an error."""
    from nlap_local.eval.run import store_for

    store = store_for(run_dir)
    if not store.path.is_file():
        raise NlapError(f"{run_dir} has no {store.path.name}: not a sweep run folder, or nothing ran yet.",
                        hint="Start one with `nlap eval --out RUN ...`.")
    records = list(store.load(repair=False).records)
    return aggregate(records), records


def percent(value: float) -> str:
    return f"{100 * value:.0f}"


def success_cell(stats: Stats | None) -> str:
    """"67 [21-94] n=3": success %, its Wilson 95 % interval and the episode count."""
    if stats is None or not stats.n:
        return "-"
    low, high = stats.interval
    return f"{percent(stats.rate)} [{percent(low)}-{percent(high)}] n={stats.n}"


def paper_table(results: Results, title: str, level: str, rows: Sequence[PaperRow],
                average: Sequence[int]) -> Table:
    """One of the paper's tables: our columns, then the published ones; averages as the paper's (mean of rates)."""
    columns = results.column_list()
    body = []
    for row in rows:
        ours = [success_cell(results.get(row.task, level, c)) for c in columns]
        body.append((str(row.number), row.task, *ours, *(str(r) for r in row.rates)))
    pairs = [(r.task, level) for r in rows]
    means = []
    for column in columns:
        mean, have = results.average(pairs, column)
        means.append("-" if mean is None else percent(mean) + ("" if have == len(rows) else f" ({have} of {len(rows)} tasks)"))
    body.append(("", "average", *means, *(str(a) for a in average)))
    note = (f"Ours: success % [Wilson 95 % interval] n=episodes, at {level}; averages are the unweighted mean of "
            "the per-task rates, as the paper computes them. Published columns: the paper's GPT-3.5-turbo-1106 "
            "results (>= 30 episodes per task), VIMA 200M and Instruct2Act as the paper quotes them.")
    if any("(ours)" in c.label for c in columns):
        note += (" Columns marked (ours) add modes the paper did not have (anchored coordinates, a matching table, "
                 "self-consistency, the closed loop: docs/planner.md; code as policies: docs/cap.md): they are not "
                 "the paper's protocol.")
    return Table(title, ("#", "task", *(c.label for c in columns), *PAPER_COLUMNS), tuple(body), note)


def other_table(results: Results) -> Table | None:
    """Tasks and levels outside the paper's two tables (twist, novel_adj_and_noun, L2/L3 runs ...)."""
    from nlap_local.tasks import NUMBERS

    paper = {(r.task, PLACEMENT_LEVEL) for r in PLACEMENT} | {(r.task, NOVEL_LEVEL) for r in NOVEL_TASK}
    pairs = [p for p in results.pairs() if p not in paper]
    if not pairs:
        return None
    columns = results.column_list()
    body = tuple((str(NUMBERS.get(t, "")), t, lv, *(success_cell(results.get(t, lv, c)) for c in columns))
                 for t, lv in pairs)
    return Table("Other tasks and levels", ("#", "task", "level", *(c.label for c in columns)), body,
                 "Not in the paper's tables (the paper excluded twist and novel_adj_and_noun).")


def outputs_table(results: Results) -> Table:
    """Per column: invalid outputs, why episodes failed, tokens and speed."""
    body = []
    for column in results.column_list():
        s = results.columns[column]
        reasons = ", ".join(f"{r} {n}" for r, n in s.reasons.most_common()) or "-"
        scripted = column.model in BASELINES  # no model: the scripted text's word counts mean nothing
        body.append((column.label, str(s.n), f"{percent(s.rate)} %", f"{s.early_successes} of {s.successes}",
                     f"{percent(s.invalid_rate)} %", reasons,
                     "-" if scripted else f"{s.mean(s.prompt_tokens):.0f}",
                     "-" if scripted else f"{s.mean(s.completion_tokens):.0f}",
                     f"{s.sweep_tokens_per_second:.1f}" if s.llm_seconds else "-",
                     f"{s.tokens_per_second:.1f}" if s.llm_seconds else "-",
                     f"{s.episodes_per_hour:.0f}" if s.wall_seconds else "-", f"{s.mean(s.seconds):.2f}"))
    header = ("column", "episodes", "success", "solved before the plan's end", "invalid output", "failure reasons (episodes)",
              "mean prompt tokens", "mean completion tokens", "tokens/s (sweep)", "tokens/s (one episode)",
              "episodes/h", "s/episode")
    return Table("Outputs, failures and speed", header, tuple(body),
                 "Solved before the plan's end: successes reached before the plan's last action (VIMA-Bench checks "
                 "success after every step, so a plan can also succeed by trying destinations in turn). "
                 "Invalid output: the model's text held no valid plan (no_valid_plan; for code as policies also "
                 "program_rejected and program_error). tokens/s (sweep) and episodes/h: the column's completion "
                 "tokens and episodes over its share of the sweep's wall time (episodes in flight together share "
                 "it), the throughput at any K. tokens/s (one episode): completion tokens over each episode's own "
                 "prefill + decode time, one sequence's speed. s/episode: the whole episode (describe, plan, "
                 "execute) from its start to its end, the latency (at K > 1 beside the others in flight).")


def tables(results: Results) -> list[Table]:
    """Every table of the report, in order."""
    out = [paper_table(results, "Placement generalization (L1)", PLACEMENT_LEVEL, PLACEMENT, PLACEMENT_AVERAGE),
           paper_table(results, "Novel task generalization (L4)", NOVEL_LEVEL, NOVEL_TASK, NOVEL_TASK_AVERAGE)]
    other = other_table(results)
    return out + ([other] if other else []) + [outputs_table(results)]


def write_csv(results: Results, path: Path) -> Path:
    """One row per task x level x column."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_FIELDS)
        for task, level in results.pairs():
            for column in results.column_list():
                s = results.get(task, level, column)
                if s is not None:
                    writer.writerow(_csv_row(task, level, column, s))
    return path


def _csv_row(task: str, level: str, column: Column, s: Stats) -> list[Any]:
    low, high = s.interval
    reasons = ";".join(f"{r}={n}" for r, n in sorted(s.reasons.items()))
    return [task, level, column.model, column.condition, column.describer, s.n, s.successes, round(s.rate, 6),
            round(low, 6), round(high, 6), s.early_successes, s.invalid, round(s.invalid_rate, 6), round(s.mean(s.prompt_tokens), 2),
            round(s.mean(s.completion_tokens), 2), round(s.tokens_per_second, 3), round(s.mean(s.seconds), 4),
            reasons]


def header_lines(run_dir: Path, records: Sequence[dict[str, Any]]) -> list[str]:
    """What the run is: where, how many records, provenance, when."""
    revisions = sorted({str(r.get("git_revision")) for r in records})
    versions = sorted({str(r.get("package_version")) for r in records})
    times = sorted(str(r.get("finished_at")) for r in records if r.get("finished_at"))
    seconds = sum(float((r.get("seconds") or {}).get("total", 0.0)) for r in records)
    shas = sorted({f"{r['model']} {str(r.get('model_sha256'))[:12]}" for r in records if r.get("model_sha256")})
    lines = [f"# NLaP evaluation: {run_dir.name}", "", f"* run folder: `{run_dir}`",
             f"* episodes: {len(records)}; episode time summed: {seconds / 60:.1f} min",
             f"* package {', '.join(versions)}; git {', '.join(revisions)}"]
    if shas:
        lines.append(f"* model files (sha256): {'; '.join(shas)}")
    if times:
        lines.append(f"* finished between {times[0]} and {times[-1]}")
    return [*lines, ""]


def write_report(run_dir: Path, plots: bool = True, html: bool = True) -> dict[str, Any]:
    """Write report.md, results.csv, the figures plots/<name>.png and .pdf (and report.html); returns the paths
    (the figures' PNGs under "plots") and the tables."""
    results, records = load_results(run_dir)
    made = tables(results)
    files = {"report": run_dir / "report.md", "csv": write_csv(results, run_dir / "results.csv")}
    plot_paths: list[Path] = []
    if plots:
        from nlap_local.eval.figures import write_figures

        plot_paths = write_figures(results, run_dir / "plots")
    parts = header_lines(run_dir, records) + [t.markdown() + "\n" for t in made]
    if plot_paths:
        parts += ["## Figures", ""]
        for p in plot_paths:
            parts += [f"![{p.stem}](plots/{p.name})", "", f"[{p.stem}.pdf](plots/{p.stem}.pdf)", ""]
    files["report"].write_text("\n".join(parts), encoding="utf-8")
    if html:
        from nlap_local.eval.html import write_html

        files["html"] = write_html(run_dir, records, made, figures=plot_paths)
    return {"files": {k: str(v) for k, v in files.items()}, "plots": [str(p) for p in plot_paths],
            "tables": made}
