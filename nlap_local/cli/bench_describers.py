"""`nlap bench describers`: each describer's accuracy, detection and cost against ground truth, with confusion figures."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

import click

from nlap_local.cli.output import emit_json, emit_table, json_option, run_json
from nlap_local.core.progress import note

DEFAULT_DESCRIBERS = ("learned", "noisy:preset=learned")


@click.command("describers")
@click.option("--describer", "describers", multiple=True,
              help="A describer or label (repeatable); default: learned and noisy:preset=learned.")
@click.option("--seeds", type=click.IntRange(1, 100), default=3, show_default=True,
              help="Held-out seeds per task and level, from 600000 (the learned describer never trained on them).")
@click.option("--tasks", default="all", show_default=True, help="Comma-separated task ids, or 'all'.")
@click.option("--bench", default="kit", show_default=True, help="kit, or vimabench (the original, after `make vimabench`).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("runs/bench-describers"),
              show_default=True, help="Folder for results.json and each describer's confusion matrices (PNG).")
@json_option
def bench_describers(describers: tuple[str, ...], seeds: int, tasks: str, bench: str, out: Path,
                     as_json: bool) -> None:
    """For each describer, one process each (so peak RSS is its own): shape, texture and rotation accuracy for
    prompt pictures and the workspace apart, detection precision and recall, centre error in LLM units,
    time per image and peak RSS, against ground truth on held-out seeds of every task at every level.

    Writes the confusion matrices of shapes and textures as figures into --out. About 1 minute per
    describer and seed on 2 cores.
    """
    from nlap_local.core.errors import NlapError
    from nlap_local.perception import describer_spec

    chosen = describers or DEFAULT_DESCRIBERS
    for describer in chosen:
        try:
            describer_spec(describer)
        except NlapError as error:
            raise click.BadParameter(str(error), param_hint="--describer") from None
    results: list[dict[str, Any]] = []
    for describer in chosen:
        note(f"bench describers: {describer} on {bench}, {seeds} seed(s) of {tasks} tasks")
        command = [sys.executable, "-m", "nlap_local.benchmarks.describers", "--describer", describer,
                   "--seeds", str(seeds), "--tasks", tasks, "--bench", bench, "--json"]
        results.append(run_json(command, f"describer {describer!r}"))
    from nlap_local.benchmarks.confusion_figure import write_confusions

    out.mkdir(parents=True, exist_ok=True)
    figures = [str(p) for r in results for p in write_confusions(r, out, stem(r["describer"]))]
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    if as_json:
        emit_json({"results": results, "figures": figures})
        return
    rows = []
    for r in results:
        for group in ("prompt", "scene"):
            g = r[group]
            rows.append([r["describer"], group, g["objects"], pct(g["shape"]), pct(g["texture"]),
                         "-" if not g["rotated"] else f"{pct(g['rotation_within_15'])} ({g['rotated']})",
                         pct(g["precision"]), pct(g["recall"]),
                         "-" if g["centre_error"] is None else f"{g['centre_error']:.1f}",
                         r["ms_per_image"], r["peak_rss_mb"]])
    emit_table(f"nlap bench describers on {bench}, seeds {results[0]['seeds'][0]}-{results[0]['seeds'][1]}",
               ["describer", "objects", "n", "shape", "texture", "rotation <= 15 (n)", "precision", "recall",
                "centre error", "ms / image", "peak RSS MB"], rows)
    click.echo(f"figures: {', '.join(figures)}", err=True)


def stem(describer: str) -> str:
    """A file name for a describer label: noisy:preset=learned -> noisy-preset-learned."""
    return re.sub(r"[^A-Za-z0-9_.]+", "-", describer).strip("-")


def pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.1%}"
