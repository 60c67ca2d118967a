"""`nlap eval` (run a resumable sweep), `nlap report RUN` (tables, CSV, plots, HTML), `nlap compare RUN...`."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from nlap_local.backends.options import SPECULATE_MOST
from nlap_local.cli.output import emit_json, json_option, option_pairs

if TYPE_CHECKING:
    from nlap_local.eval.sweep import SweepConfig

RUNS_DIR = Path("runs")


def _split(values: tuple[str, ...]) -> tuple[str, ...]:
    """Repeated flags and comma-separated lists both work: --tasks a,b --tasks c."""
    return tuple(v.strip() for value in values for v in value.split(",") if v.strip())


def _config(config_path: Path | None, resume: Path | None, flags: dict[str, Any]) -> tuple[Any, Path | None]:
    """The sweep: a TOML file (or a run folder's saved sweep), with any flags given overriding it."""
    from nlap_local.eval.run import load_run_config
    from nlap_local.eval.sweep import SweepConfig, load_sweep, validate

    given = {k: v for k, v in flags.items() if v not in (None, ())}
    if resume is not None:  # flags change the saved sweep; a change of settings is then caught per cell
        saved = load_run_config(resume)
        return (validate(replace(saved, **given)) if given else saved), resume
    config = load_sweep(config_path) if config_path else SweepConfig(tasks=("paper",))
    return (validate(replace(config, **given)) if given or not config_path else config), None


def _with_options(describers: tuple[str, ...], pairs: tuple[str, ...]) -> tuple[str, ...]:
    """The --describer labels with every -o KEY=VALUE added to each (describers' names are never split at
    commas: a label's options are)."""
    from nlap_local.perception import describer_spec

    options = option_pairs(pairs, "--describer-option")
    if options and not describers:
        raise click.BadParameter("give the describer the options are for with --describer",
                                 param_hint="--describer-option")
    return tuple(describer_spec(d, options).label for d in describers) if options else describers


def _default_out(config: Any) -> Path:
    """runs/<name>: the TOML's name, or a hash of the flags, so that the same command resumes the same run."""
    import json

    from nlap_local.core.hashing import sha256_text

    if config.source != "flags":
        return RUNS_DIR / config.name
    # where the episodes run is no part of what they are: the same sweep on Ray resumes the local folder
    settings = {k: v for k, v in config.to_dict().items() if k not in ("executor", "address")}
    return RUNS_DIR / f"sweep-{sha256_text(json.dumps(settings, sort_keys=True))[:8]}"


@click.command("eval")
@click.option("--config", "-c", "config_path", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="Sweep TOML file (see configs/); flags given beside it override its values.")
@click.option("--resume", type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="Continue the sweep saved in this run folder.")
@click.option("--tasks", multiple=True, help="'paper' (the 15 tasks of the paper's tables), 'all', or task names.")
@click.option("--level", "levels", multiple=True,
              help="'paper' (each task at its paper level: L1, novel tasks L4), 'all', or L1..L4.")
@click.option("--episodes", type=click.IntRange(1), default=None, help="Episodes (seeds) per task and level.")
@click.option("--first-seed", type=click.IntRange(0), default=None, help="First seed (default 0).")
@click.option("--model", "models", multiple=True,
              help="Catalog model id; or a reference: a .gguf file, a Hugging Face folder, openai:http://HOST:PORT/v1#NAME, ollama/NAME or llama-server[:PORT]/NAME (docs/backends.md); or a baseline: oracle, "
                   "random, perfect-text. Repeatable: two server models are two columns.")
@click.option("--condition", "conditions", multiple=True,
              help="Prompt condition: cot, no_cot, zero_shot; add our modes with +: +anchored, +anchored-point, "
              "+matching, +matching-first, +scN, +closed (e.g. cot+anchored+matching); cap-cot, cap-no_cot: code as policies "
              "(ours). Repeatable.")
@click.option("--describer", "describers", multiple=True,
              help="Describer: ground_truth, noisy, learned, pixels, vlm, or a label with options "
                   "(noisy:p_shape=0.2,sigma=8; vlm:model=llama-server/NAME). Repeatable.")
@click.option("--describer-option", "-o", "describer_options", multiple=True, metavar="KEY=VALUE",
              help="An option for every --describer given (noisy: p_texture, p_shape, p_drop, sigma, "
                   "sigma_rotation, base). Repeatable; for differently configured describers use labels.")
@click.option("--bench", "benches", multiple=True,
              help="Episode source: kit (the kit's re-created VIMA-Bench, the default) or vimabench (the original VIMA-Bench, after `make vimabench`). Repeatable.")
@click.option("--backend", default=None, help="Backend for the models (default: each catalog entry's first).")
@click.option("--max-tokens", type=click.IntRange(1, 32768), default=None,
              help="Completion token limit (default: each model's catalog [decoding], then the sweep's).")
@click.option("--temperature", type=click.FloatRange(0), default=None, help="Sampling temperature; 0 is greedy.")
@click.option("--top-p", type=click.FloatRange(0, 1, min_open=True), default=None, help="Nucleus sampling mass.")
@click.option("--top-k", type=click.IntRange(0), default=None, help="Top-k cut (0: none).")
@click.option("--sampling-seed", type=click.IntRange(0), default=None, help="Seed of the sampler (temperature > 0).")
@click.option("--parallel", type=click.IntRange(1, 64), default=None,
              help="Model episodes in flight: llama.cpp decodes their LLM calls together in one context "
                   "(default 1: one after another).")
@click.option("--batch-invariant/--no-batch-invariant", "batch_invariant", default=None,
              help="llama.cpp: decode in fixed-shape steps, so an episode's text is the same at any --parallel and "
                   "beside any other episodes (costs most at --parallel 1; the reproduction sweeps turn it on).")
@click.option("--speculate", type=click.IntRange(0, SPECULATE_MOST), default=None,
              help="llama.cpp: decode up to N guessed tokens a step, looked up in each episode's own prompt and "
                   "output and kept where the model picks them (default 0; with --batch-invariant the records "
                   "are the same as without it; docs/backends.md, \"Speculation from the prompt\").")
@click.option("--n-ctx", "n_ctx", type=click.IntRange(256, 131072), default=None,
              help="Context window of a local backend, per sequence, in tokens (default: min(model's, 4096), more "
                   "for closed loops and programs; never past the model's own). Raise it when a prompt plus "
                   "max_tokens does not fit.")
@click.option("--workers", type=click.IntRange(1, 64), default=None,
              help="Processes for the oracle/random/perfect-text baselines (models always run in one).")
@click.option("--executor", type=click.Choice(["local", "ray"]), default=None,
              help="Where model episodes run: this process (local, the default) or a Ray cluster's actors, one "
                   "per node, with this process the only writer of the run folder (needs the ray extra).")
@click.option("--address", default=None,
              help="With --executor ray: the cluster (host:port of `ray start --head`, or 'auto' for the one "
                   "started on this machine); without it a Ray instance is started here for the sweep.")
@click.option("--transcripts/--no-transcripts", default=None, help="Save a JSON transcript per episode.")
@click.option("--gifs/--no-gifs", default=None, help="Save a top-view GIF beside each transcript.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run folder (default runs/<sweep name>); rerunning with the same folder resumes.")
@click.option("--rerun-changed", is_flag=True,
              help="Run again the finished episodes whose settings (model file, backend, decoding, task version, "
                   "prompt files) changed since their record; without it such a resume is refused.")
@click.option("--retry-errors", is_flag=True,
              help="Run again the finished episodes whose model server failed them (reason backend_error: an "
                   "outage, not a model result); their new records replace the old ones.")
@click.option("--report/--no-report", "make_report", default=True, show_default=True,
              help="Write report.md, results.csv, plots and report.html at the end.")
@click.option("--dry-run", is_flag=True,
              help="Print what the sweep would run and its ETA, then stop: nothing runs, nothing is written. The "
                   "ETA counts the episodes not yet recorded in the run folder, each at the pace of the folder's own "
                   "records of its model and condition, else at a measured pace (docs/eval.md); a real run prints "
                   "the same before its first episode and updates it as episodes finish.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@json_option
def eval_command(config_path: Path | None, resume: Path | None, tasks: tuple[str, ...], levels: tuple[str, ...],
                 episodes: int | None, first_seed: int | None, models: tuple[str, ...],
                 conditions: tuple[str, ...], describers: tuple[str, ...], describer_options: tuple[str, ...],
                 benches: tuple[str, ...], backend: str | None,
                 max_tokens: int | None, temperature: float | None, top_p: float | None, top_k: int | None,
                 sampling_seed: int | None, parallel: int | None, batch_invariant: bool | None, speculate: int | None,
                 n_ctx: int | None,
                 workers: int | None,
                 executor: str | None, address: str | None, transcripts: bool | None, gifs: bool | None,
                 out: Path | None, rerun_changed: bool, retry_errors: bool, make_report: bool, dry_run: bool,
                 quiet: bool, as_json: bool) -> None:
    """Run a sweep: benches x tasks x levels x episodes x models x conditions x describers, resumable.

    Every finished episode is appended to RUN/records.jsonl at once; Ctrl-C or a kill loses nothing, and
    the same command (or `nlap eval --resume RUN`) skips what is done. Example:

      nlap eval --tasks paper --episodes 30 --model qwen2.5-coder-0.5b-instruct-q4_k_m --condition cot --parallel 8

    A model is a catalog id or a reference: `--model ~/models/my.Q4_K_M.gguf`, `--model
    openai:http://127.0.0.1:8080/v1#qwen2.5-7b`, `--model ollama/llama3.1` (docs/backends.md).

    Before the first episode it prints the ETA of the episodes not yet recorded, each model and condition at
    the run's own pace where its records suffice, else at a measured one, with the source; `--dry-run` prints
    only that (docs/eval.md, "How long a sweep takes").
    """
    from nlap_local.eval.estimate import clock
    from nlap_local.eval.run import plan_sweep, run_sweep

    flags = {"tasks": _split(tasks), "levels": _split(levels), "episodes": episodes, "first_seed": first_seed,
             "models": _split(models), "conditions": _split(conditions),
             "describers": _with_options(describers, describer_options), "benches": _split(benches),
             "backend": backend, "max_tokens": max_tokens, "temperature": temperature, "top_p": top_p,
             "top_k": top_k, "sampling_seed": sampling_seed, "parallel": parallel,
             "batch_invariant": batch_invariant, "speculate": speculate, "n_ctx": n_ctx,
             "workers": workers, "executor": executor, "address": address, "transcripts": transcripts,
             "gifs": gifs}
    config, run_dir = _config(config_path, resume, flags)
    run_dir = run_dir or out or _default_out(config)
    if dry_run:
        plan = plan_sweep(config, run_dir, rerun_changed=rerun_changed, retry_errors=retry_errors)
        if as_json:
            emit_json({"run": str(run_dir), **plan.to_dict()})
        else:
            click.echo("\n".join(f"eval: {line}" for line in plan.lines()))
        return
    result = run_sweep(config, run_dir, progress=not quiet, rerun_changed=rerun_changed, retry_errors=retry_errors)
    summary: dict[str, Any] = {"run": str(run_dir), "episodes": result.total, "ran": result.ran,
                               "skipped": result.skipped, "rerun_changed": result.rerun_changed,
                               "retried": result.retried,
                               "seconds": round(result.seconds, 1), "eta_at_start_seconds":
                                   None if result.planned_seconds is None else round(result.planned_seconds, 1)}
    again = "".join(f" ({n} of them again, {why})" for n, why in ((result.rerun_changed, "their settings had changed"),
                                                                (result.retried, "their model server had failed")) if n)
    eta = f" (ETA at the start {clock(result.planned_seconds)})" if result.ran and result.planned_seconds is not None else ""
    click.echo(f"eval: {result.ran} episodes run{again}, {result.skipped} already done, {result.total} in the "
               f"sweep; {clock(result.seconds)}{eta}. Records: {run_dir / 'records.jsonl'}", err=True)
    summary.update(_costs(run_dir, config))
    if summary["prompt_tokens"]:
        click.echo(f"eval: prompt tokens evaluated {summary['prompt_tokens_evaluated']:,} of "
                   f"{summary['prompt_tokens']:,} ({summary['prompt_tokens_evaluated'] / summary['prompt_tokens']:.3f}; "
                   "the rest reused from the previous prompt's KV state) over this sweep's model episodes; "
                   f"peak RSS {summary['peak_rss_mb']:.0f} MB (largest worker {summary['workers_peak_rss_mb']:.0f} MB).",
                   err=True)
    if result.backend_failures:
        summary["backend_failures"] = result.backend_failures
        click.echo(f"eval: {result.backend_failures} of those episodes failed in the model's backend (reason "
                   "backend_error; the records' plan_error says how); they count as failures.", err=True)
    if make_report:
        report = _report(run_dir, True, True)
        summary["files"] = report["files"]
        if not as_json:
            _print_tables(report["tables"][:2])
            click.echo(f"\nReport: {report['files']['report']}")
        summary["tables"] = [t.to_dict() for t in report["tables"]]
    if as_json:
        emit_json(summary)


def _costs(run_dir: Path, config: SweepConfig) -> dict[str, Any]:
    """Prompt tokens over the sweep's model records, and this process's peak memory."""
    import resource

    from nlap_local.eval.run import store_for
    from nlap_local.eval.store import cell_key
    from nlap_local.eval.sweep import BASELINES, cells

    # a run folder often holds other cells too (runs/modes: one --model/--condition at a time)
    wanted = {cell.key for cell in cells(config) if cell.model not in BASELINES}
    records = [r for r in store_for(run_dir).load(repair=False).records if cell_key(r) in wanted]
    total = sum(r["prompt_tokens"] for r in records)
    reused = sum(r["prompt_tokens_reused"] for r in records)
    return {"prompt_tokens": total, "prompt_tokens_evaluated": total - reused,
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "workers_peak_rss_mb": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024, 1)}


def _report(run_dir: Path, plots: bool, html: bool) -> dict[str, Any]:
    from nlap_local.eval.report import write_report

    return write_report(run_dir, plots=plots, html=html)


def _print_tables(tables: Any) -> None:
    for table in tables:
        click.echo("\n" + table.markdown())


@click.command("report")
@click.argument("run_dir", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--plots/--no-plots", default=True, show_default=True, help="Figures in plots/ (PNG and PDF).")
@click.option("--html/--no-html", default=True, show_default=True, help="report.html: the viewer of every episode.")
@click.option("--open", "open_page", is_flag=True, help="Open report.html in the default browser ($BROWSER) afterwards.")
@json_option
def report(run_dir: Path, plots: bool, html: bool, open_page: bool, as_json: bool) -> None:
    """Write RUN/report.md, results.csv, plots/ (PNG + PDF figures) and report.html, and print the tables."""
    if open_page and not html:
        raise click.UsageError("--open needs the page: drop --no-html.")
    made = _report(run_dir, plots, html)
    if as_json:
        emit_json({"files": made["files"], "plots": made["plots"], "tables": [t.to_dict() for t in made["tables"]]})
    else:
        _print_tables(made["tables"])
        click.echo(f"\nReport: {made['files']['report']}  (also {made['files']['csv']}"
                   + (f", {made['files']['html']}" if "html" in made["files"] else "") + ")")
    if open_page:
        _open_in_browser(Path(made["files"]["html"]))


def _open_in_browser(page: Path) -> None:
    import webbrowser

    url = page.resolve().as_uri()
    if not webbrowser.open(url):
        click.echo(f"report: no browser found to open {url}; open it by hand (or set $BROWSER).", err=True)


@click.command("compare")
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False, exists=True, path_type=Path))
@json_option
def compare(run_dirs: tuple[Path, ...], as_json: bool) -> None:
    """Leaderboard of the models in one or more runs: success per level, CoT gain, invalid outputs, speed."""
    from nlap_local.eval.compare import leaderboard, merged_records, mixing

    records = merged_records(list(run_dirs))
    table = leaderboard(records)
    notes = mixing(records)
    for line in notes:
        click.echo(f"compare: mixed records: {line}", err=True)
    if as_json:
        emit_json({"runs": [str(r) for r in run_dirs], **table.to_dict(), "mixed": notes})
        return
    click.echo(table.markdown())
    sys.stdout.flush()
