"""`nlap tasks [check]`, `nlap oracle` and `nlap show`: list and check the VIMA tasks, measure the oracle, look."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from nlap_local.cli.output import emit_json, emit_table, json_option

LEVEL_CHOICES = click.Choice(["L1", "L2", "L3", "L4", "all"], case_sensitive=False)


@click.group("tasks", invoke_without_command=True)
@json_option
@click.pass_context
def tasks(ctx: click.Context, as_json: bool) -> None:
    """List the 17 tasks with their numbers, versions, levels, primitive and step budget.

    `nlap tasks check TASK...` runs the conformance checks on tasks.
    """
    if ctx.invoked_subcommand is not None:
        return
    from nlap_local.tasks import TASK_IDS, get_task

    rows: list[dict[str, Any]] = []
    for task_id in TASK_IDS:
        task = get_task(task_id)
        rows.append({"number": task.number, "task": task_id, "version": task.version, "title": task.title,
                     "levels": list(task.levels), "primitive": task.primitive, "step_budget": task.step_budget})
    if as_json:
        emit_json({"tasks": rows})
        return
    emit_table("VIMA-Bench tasks", ["#", "task", "version", "levels", "primitive", "budget", "title"],
               [[r["number"], r["task"], r["version"], " ".join(r["levels"]), r["primitive"], r["step_budget"],
                 r["title"]] for r in rows], justify={"#": "right", "version": "right", "budget": "right"})


@tasks.command("check")
@click.argument("task_names", nargs=-1, required=True)
@click.option("--level", "levels", multiple=True, type=click.Choice(["L1", "L2", "L3", "L4"], case_sensitive=False),
              help="Levels to check (repeatable; default: every level the task exists at).")
@click.option("--seeds", type=click.IntRange(1, 1000), default=3, show_default=True,
              help="Seeds per level (0 .. N-1).")
@click.option("--no-sim", is_flag=True, help="Skip the oracle check (no PyBullet episode is built).")
@json_option
def check(task_names: tuple[str, ...], levels: tuple[str, ...], seeds: int, no_sim: bool, as_json: bool) -> None:
    """Run the conformance checks on tasks (ids, numbers, aliases, or 'all'); exit 1 if any fails.

    Metadata (id, number, version, primitive, levels, step budget), determinism of sampling, prompt
    placeholders against assets, objects named by goals and distractors, and that the episode is not done
    at build and the privileged oracle solves it within the budget.
    """
    from nlap_local.tasks import TASK_IDS
    from nlap_local.tasks.check import check_task

    names = list(TASK_IDS) if [n.lower() for n in task_names] == ["all"] else list(task_names)
    reports = [check_task(name, [lv.upper() for lv in levels] or None, range(seeds), simulate=not no_sim)
               for name in names]
    failures = [(rep.task, r) for rep in reports for r in rep.failures]
    if as_json:
        emit_json({"ok": not failures, "tasks": [
            {"task": rep.task, "ok": rep.ok, "checks": [vars(r) for r in rep.results]} for rep in reports]})
    else:
        rows = []
        for rep in reports:
            for name in dict.fromkeys(r.check for r in rep.results):
                mine = [r for r in rep.results if r.check == name]
                bad = [r for r in mine if not r.ok]
                where = "; ".join(f"{r.level or '-'} seed {r.seed}: {r.detail}" if r.seed is not None
                                  else f"{r.level or '-'}: {r.detail}" for r in bad[:3])
                rows.append([rep.task, name, f"{len(mine) - len(bad)}/{len(mine)}", "ok" if not bad else "FAIL", where])
        emit_table("task conformance", ["task", "check", "passed", "", "first failures"], rows,
                   justify={"passed": "right"})
    if failures:
        raise click.exceptions.Exit(1)


@click.command("oracle")
@click.option("--tasks", "task_names", default="all", show_default=True,
              help="Comma-separated task ids, numbers or aliases, or 'all'.")
@click.option("--level", type=LEVEL_CHOICES, default="L1", show_default=True,
              help="Generalization level; 'all' runs every level each task exists at.")
@click.option("--episodes", type=click.IntRange(1, 100000), default=100, show_default=True,
              help="Episodes per task and level (seeds SEED .. SEED + EPISODES - 1).")
@click.option("--seed", type=int, default=0, show_default=True, help="First seed.")
@click.option("--bench", default="kit", show_default=True,
              help="Episode source: kit, or vimabench (the original's own oracle, after `make vimabench`).")
@json_option
def oracle(task_names: str, level: str, episodes: int, seed: int, bench: str, as_json: bool) -> None:
    """Run the privileged oracle and print its success rate per task and level."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from nlap_local.env.source import OracleEpisode
    from nlap_local.eval.benches import KIT, get_bench
    from nlap_local.tasks.oracle_run import plan, run_episode, run_table

    names = None if task_names.strip().lower() == "all" else [t.strip() for t in task_names.split(",") if t.strip()]
    levels = ["L1", "L2", "L3", "L4"] if level.lower() == "all" else [level.upper()]
    source = get_bench(bench)
    run: Callable[[str, str, int], OracleEpisode] = run_episode
    if source.name == KIT:
        pairs = plan(names, levels)
    else:
        ids = list(source.task_ids()) if names is None else [source.canonical(t) for t in names]
        pairs, run = [(t, lv) for lv in levels for t in ids if lv in source.levels(t)], source.run_oracle
        if not pairs:
            raise click.UsageError(f"The {source.name} bench evaluates none of these tasks at {', '.join(levels)}.")
    seeds = list(range(seed, seed + episodes))
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(file=sys.stderr), transient=True) as bar:
        job = bar.add_task("oracle", total=len(pairs) * len(seeds))

        def tick(ep: object) -> None:
            bar.update(job, advance=1, description=f"oracle {getattr(ep, 'task', '')} {getattr(ep, 'level', '')}")

        tallies = run_table(pairs, seeds, tick, run)
    records: list[dict[str, Any]] = [{"task": t.task, "level": t.level, "episodes": t.episodes, "successes": t.successes,
                "success_rate": round(t.rate, 4), "failures": dict(t.reasons.most_common()),
                "failed_seeds": t.failed_seeds} for t in tallies]
    if as_json:
        emit_json({"seeds": [seeds[0], seeds[-1]], "results": records})
        return
    rows = [[r["task"], r["level"], r["episodes"], r["successes"], f"{100 * r['success_rate']:.1f}%",
             "; ".join(f"{k} x{v}" for k, v in list(r["failures"].items())[:2])] for r in records]
    emit_table(f"oracle success (seeds {seeds[0]}..{seeds[-1]})", ["task", "level", "episodes", "successes", "rate",
                                                                 "main failures"], rows,
               justify={"episodes": "right", "successes": "right", "rate": "right"})


@click.command("show")
@click.option("--task", "task_name", required=True, help="Task id, number or alias.")
@click.option("--seed", type=int, default=0, show_default=True, help="Episode seed.")
@click.option("--level", type=click.Choice(["L1", "L2", "L3", "L4"], case_sensitive=False), default=None,
              help="Generalization level (default: the first level the task exists at).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for the pictures (created if missing).")
@json_option
def show(task_name: str, seed: int, level: str | None, out_dir: Path, as_json: bool) -> None:
    """Write an episode as pictures: prompt.png (the prompt's text with its images inline, front views),
    prompt_top.png (the same with top views), front.png and top.png (the scene) and spec.json."""
    from nlap_local.tasks import get_task
    from nlap_local.tasks.picture import write_show

    task = get_task(task_name)
    chosen = level.upper() if level else task.levels[0]
    spec = task.sample(seed, chosen)
    paths = write_show(task, spec, out_dir)
    if as_json:
        emit_json({"task": task.id, "level": chosen, "seed": seed, "prompt": spec.prompt.text,
                   "files": [str(p) for p in paths]})
        return
    click.echo(spec.prompt.text)
    emit_table(f"{task.id} {chosen} seed {seed}", ["file"], [[str(p)] for p in paths])
