"""`nlap sim ...` (look at the simulated world) and `nlap bench sim` (its speed and memory)."""

from __future__ import annotations

from pathlib import Path

import click

from nlap_local.cli.output import emit_json, emit_table, json_option


@click.group()
def sim() -> None:
    """The PyBullet tabletop world: render scenes, shapes and textures to check them by eye."""


@sim.command("render")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random scenes.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for the PNGs (created if missing).")
@click.option("--scenes", type=click.IntRange(1, 50), default=5, show_default=True,
              help="How many random scenes (6 objects each; 5 cover every shape).")
@json_option
def render(seed: int, out_dir: Path, scenes: int, as_json: bool) -> None:
    """Write PNGs: random scenes (front, top and their segmentation), every shape in four textures
    (shapes.png) and every texture (textures.png)."""
    from nlap_local.sim.sheets import write_renders

    click.echo(f"rendering {scenes} scenes and the contact sheets into {out_dir} ...", err=True)
    paths = write_renders(out_dir, seed, scenes)
    if as_json:
        emit_json({"seed": seed, "files": [str(p) for p in paths]})
    else:
        emit_table(f"sim render (seed {seed})", ["file"], [[str(p)] for p in paths])


@click.command("sim")
@click.option("--reps", type=click.IntRange(1, 1000), default=20, show_default=True, help="Repetitions per step.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the benchmark scenes.")
@json_option
def bench_sim(reps: int, seed: int, as_json: bool) -> None:
    """Medians over --reps of: scene build (6 objects), both renders, one pick-and-place, one sweep; and RSS."""
    from nlap_local.benchmarks.sim import run

    click.echo(f"benchmarking the simulator ({reps} repetitions) ...", err=True)
    rows, rss_mb = run(reps, seed)
    if as_json:
        emit_json({"reps": reps, "rows": [r.__dict__ for r in rows], "peak_rss_mb": rss_mb, "rss_target_mb": 400})
        return
    table = [[r.name, f"{r.median_ms:.1f}", f"{r.p10_ms:.1f}-{r.p90_ms:.1f}",
              "" if r.target_ms is None else f"<= {r.target_ms:.0f}",
              "" if r.target_ms is None else ("ok" if r.median_ms <= r.target_ms else "over")] for r in rows]
    table.append(["peak process RSS (MB)", f"{rss_mb:.0f}", "", "<= 400", "ok" if rss_mb <= 400 else "over"])
    emit_table(f"nlap bench sim (median of {reps}, ms)", ["step", "median", "p10-p90", "target", ""], table,
               justify={"median": "right"})
