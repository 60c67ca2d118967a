"""`nlap bench fuzz`: arbitrary and adversarial model text through parse -> validate -> map -> execute."""

from __future__ import annotations

import click

from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.errors import NlapError


@click.command("fuzz")
@click.option("--cases", type=int, default=10000, show_default=True, help="How many generated texts.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the generator and the episodes.")
@json_option
def bench_fuzz(cases: int, seed: int, as_json: bool) -> None:
    """Feed --cases adversarial texts (truncated, wrong types, NaN/huge numbers, unknown ids, deep nesting,
    non-UTF-8, prompt echoes, ...) through the planner; every case must end as a classified outcome."""
    from nlap_local.benchmarks.fuzz import run

    if cases < 1:
        raise NlapError(f"--cases must be at least 1, not {cases}.", hint="Pass e.g. --cases 10000.")
    click.echo(f"fuzzing the planner with {cases} texts (seed {seed}) ...", err=True)
    report = run(cases, seed)
    if as_json:
        emit_json(report.to_dict())
    else:
        rows = [["cases", report.cases], ["executed in the simulator", report.executed]]
        rows += [[f"outcome: {k}", v] for k, v in sorted(report.outcomes.items())]
        rows += [["crashes (planner path)", len(report.crashes)],
                 ["crashes (backend constraint check)", len(report.check_crashes)],
                 ["peak RSS (MB)", f"{report.peak_rss_mb:.0f}"], ["wall time (s)", f"{report.wall_s:.1f}"]]
        emit_table(f"nlap bench fuzz (seed {seed})", ["", "value"], rows, justify={"value": "right"})
        for crash in report.crashes[:10]:
            click.echo(f"crash [{crash['kind']}]: {crash['error']}", err=True)
    if report.crashes:
        raise NlapError(f"{len(report.crashes)} of {report.cases} cases raised instead of ending classified.",
                        hint="Rerun with --json to see the first texts that crashed.")
