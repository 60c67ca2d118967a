"""`nlap describers [check]`: list the registered describers and run the conformance checks on one."""

from __future__ import annotations

import dataclasses
from typing import Any

import click

from nlap_local.cli.output import emit_json, emit_table, json_option, option_pairs


@click.group("describers", invoke_without_command=True)
@json_option
@click.pass_context
def describers(ctx: click.Context, as_json: bool) -> None:
    """List the describers with whether they read the benchmark's privileged side, and their options.

    `nlap describers check NAME` runs the conformance checks on a describer.
    """
    if ctx.invoked_subcommand is not None:
        return
    from nlap_local.perception import DESCRIBERS, describer
    from nlap_local.perception.base import options_of

    rows: list[dict[str, Any]] = []
    for name in DESCRIBERS:
        made = describer(name)
        doc = (type(made).__doc__ or "").strip().splitlines()[0]
        rows.append({"describer": name, "privileged": made.needs_privileged,
                     "options": options_of(made),
                     "summary": doc})
    if as_json:
        emit_json({"describers": rows})
        return
    emit_table("describers", ["describer", "privileged", "options (defaults)", "summary"],
               [[r["describer"], "yes" if r["privileged"] else "no",
                 ", ".join(f"{k}={v}" for k, v in r["options"].items()), r["summary"]] for r in rows])


@describers.command("check")
@click.argument("name")
@click.option("--option", "-o", "pairs", multiple=True, metavar="KEY=VALUE", help="A describer option, repeatable.")
@click.option("--tasks", "task_names", default="all", show_default=True,
              help="Comma-separated task ids, numbers or aliases, or 'all'.")
@click.option("--seeds", type=click.IntRange(1, 1000), default=2, show_default=True,
              help="Seeds per task (0 .. N-1), at the task's first level.")
@click.option("--bench", default="kit", show_default=True, help="Episode source: kit (the kit's re-created VIMA-Bench) or vimabench (the original, after `make vimabench`).")
@json_option
def check(name: str, pairs: tuple[str, ...], task_names: str, seeds: int, bench: str, as_json: bool) -> None:
    """Run the conformance checks on a describer (a name or a label such as noisy:p_shape=0.2); exit 1 if any
    fails.

    Whether it describes from the agent's view alone (or, if it reads the privileged side, refuses a view
    alone), determinism, that it takes no step, the form of ids, names, positions and sizes, one image per
    prompt picture with its role, and a scene mapped to segmentation ids the front view shows, with
    rotations where the task needs them.
    """
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception.check import check_describer

    source = get_bench(bench)
    chosen = None if task_names.strip().lower() == "all" else [t.strip() for t in task_names.split(",") if t.strip()]
    report = check_describer(name, source, chosen, range(seeds), option_pairs(pairs, "--option"))
    if as_json:
        emit_json({"describer": report.describer, "bench": bench, "ok": report.ok,
                   "checks": [dataclasses.asdict(r) for r in report.results]})
    else:
        rows = []
        for check_name in dict.fromkeys(r.check for r in report.results):
            mine = [r for r in report.results if r.check == check_name]
            bad = [r for r in mine if not r.ok]
            where = "; ".join(f"{r.task} seed {r.seed}: {r.detail}" for r in bad[:3])
            rows.append([check_name, f"{len(mine) - len(bad)}/{len(mine)}", "ok" if not bad else "FAIL", where])
        emit_table(f"describer conformance: {report.describer} on {bench}", ["check", "passed", "", "first failures"],
                   rows, justify={"passed": "right"})
    if not report.ok:
        raise click.exceptions.Exit(1)


@describers.command("train")
@click.option("--out", type=click.Path(dir_okay=False), default=None,
              help="Where to write the weights (their card goes beside them as .json); default: the shipped ones.")
@click.option("--epochs", type=click.IntRange(1, 200), default=None, help="Training epochs (default: the recorded setting).")
@click.option("--bench", default="kit", show_default=True, help="The bench whose renders and labels train it.")
@click.option("--rotation-bins", type=click.IntRange(0, 360), default=None,
              help="Classify rotation into this many bins per symmetry period (default 24; 0: regress its (cos, sin)).")
def train(out: str | None, epochs: int | None, bench: str, rotation_bins: int | None) -> None:
    """Train the learned describer on renders of seeds no evaluation, example or test uses (deterministic).

    Renders every task at every level it exists at, crops every object of every prompt picture and of the
    workspace, fits the CNN with a fixed seed and writes the weights with their sha256, the command, the
    seeds and the held-out accuracy. About 5 minutes on 2 cores with nothing else running.
    """
    from pathlib import Path

    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.describer_training import COMMAND, EPOCHS, ROTATION_BINS
    from nlap_local.eval.describer_training import train as fit
    from nlap_local.perception.learned import WEIGHTS

    command = COMMAND + (f" --epochs {epochs}" if epochs is not None else "") + (
        f" --bench {bench}" if bench != "kit" else "") + (
        f" --rotation-bins {rotation_bins}" if rotation_bins is not None else "")
    card = fit(get_bench(bench), Path(out) if out else WEIGHTS, epochs=epochs or EPOCHS, command=command,
               rotation_bins=ROTATION_BINS if rotation_bins is None else rotation_bins)
    accuracy = card["heldout_accuracy"]
    click.echo(f"wrote {out or WEIGHTS} (sha256 {card['sha256'][:16]}...), held-out shape "
               f"{accuracy['all']['shape']:.1%}, texture {accuracy['all']['texture']:.1%}")


@describers.command("fit-preset")
@click.option("--describer", default="learned", show_default=True, help="The describer whose errors to measure.")
@click.option("--name", default=None, help="The preset's name (default: the describer's); noisy:preset=NAME uses it.")
@click.option("--seeds", type=click.IntRange(1, 1000), default=None,
              help="Seeds per task and level (default: the recorded 10, 600100-600109, which nothing else uses).")
@click.option("--bench", default="kit", show_default=True, help="The bench whose renders are described.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Folder for NAME.json (default: the shipped presets, nlap_local/perception/presets).")
def fit_preset(describer: str, name: str | None, seeds: int | None, bench: str, out: str | None) -> None:
    """Measure a describer's confusions against ground truth and write them as a preset of the noisy describer.

    Every task at every level of seeds no evaluation, example, test, training or held-out check uses is
    described both ways; per true shape and texture the readings are counted, per shape the rotation misses
    (beyond 15 degrees), and the objects not listed. `noisy:preset=NAME` then draws errors like these
    without the describer itself (no torch). About 80 s for the learned describer on 2 cores.
    """
    from pathlib import Path

    from nlap_local.benchmarks.describer_preset import COMMAND, fit, write
    from nlap_local.eval.describer_training import PRESET_SEEDS
    from nlap_local.perception.error_model import PRESETS

    chosen = PRESET_SEEDS if seeds is None else range(PRESET_SEEDS.start, PRESET_SEEDS.start + seeds)
    command = COMMAND + (f" --describer {describer}" if describer != "learned" else "") + (
        f" --name {name}" if name else "") + (f" --seeds {seeds}" if seeds is not None else "") + (
        f" --bench {bench}" if bench != "kit" else "")
    preset = fit(describer, chosen, bench, command=command, progress=True)
    path = write(preset, Path(out) if out else PRESETS, name or describer.partition(":")[0])
    click.echo(f"wrote {path} ({preset['episodes']} episodes)")
    for group, counted in preset["groups"].items():
        objects = sum(row["n"] for row in counted["shape"].values())
        right = {kind: sum(row["read"].get(true, 0) for true, row in counted[kind].items()) / max(objects, 1)
                 for kind in ("shape", "texture")}
        click.echo(f"  {group}: {objects} objects, shapes read right {right['shape']:.1%}, textures {right['texture']:.1%}")


@describers.command("fit-background")
@click.option("--bench", default="kit", show_default=True, help="The bench whose renders are used.")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Folder for the PNGs (default: the shipped ones, nlap_local/perception/weights).")
def fit_background(bench: str, out: str | None) -> None:
    """Write the pixels describer's empty-table pictures: per camera, the workspace with no object on it, as
    the kit's renderer draws it (the calibration picture a camera-fed system takes of its empty table)."""
    from pathlib import Path

    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.describer_training import write_backgrounds
    from nlap_local.perception.pixels import BACKGROUNDS

    try:
        paths = write_backgrounds(get_bench(bench), Path(out) if out else BACKGROUNDS)
    except NotImplementedError as error:
        raise click.ClickException(f"{error}; the pixels describer runs on the kit's renders only for now") from None
    for path in paths:
        click.echo(f"wrote {path}")
