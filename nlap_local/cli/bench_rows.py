"""`nlap bench rows`: what one more row of a llama_decode costs, decode and prefill, and the ceiling it implies."""

from __future__ import annotations

import sys
from typing import Any

import click

from nlap_local.cli.output import emit_json, emit_table, json_option, run_json
from nlap_local.core.progress import note


@click.command("rows")
@click.option("--model", "models", multiple=True, help="Catalog ids or .gguf files (default: the kit's default model).")
@click.option("--ks", default="1,2,4,8,16,32", show_default=True, help="Sequences decoded together.")
@click.option("--chunks", default="1,8,32,64,128,256,512", show_default=True, help="Prefill chunk sizes.")
@click.option("--context", type=int, default=None, help="Tokens each sequence holds (default: the median episode's).")
@click.option("--prefilled", type=int, default=None, help="An episode's own prompt tokens, for the ceiling.")
@click.option("--completion", type=int, default=None, help="An episode's completion tokens, for the ceiling.")
@click.option("--steps", type=click.IntRange(1, 1000), default=8, show_default=True, help="Decode steps per repetition.")
@click.option("--repeats", type=click.IntRange(1, 100), default=3, show_default=True, help="Repetitions (medians).")
@json_option
def bench_rows(models: tuple[str, ...], ks: str, chunks: str, context: int | None, prefilled: int | None,
               completion: int | None, steps: int, repeats: int, as_json: bool) -> None:
    """Raw llama.cpp, one process per model: one decode step of K sequences at an episode's context (every
    row's logits read), prefill chunks of one sequence, and K rows with a chunk in one call; then the
    episodes per hour those rates allow at each K (each episode's tokens at the measured costs, nothing else).

    Run it alone on the machine. About a minute per small model, three for the 1.5B.
    """
    from nlap_local.backends.catalog import DEFAULT_MODEL
    from nlap_local.backends.modelref import resolve_model
    from nlap_local.core.errors import NlapError

    chosen = models or (DEFAULT_MODEL,)
    for model in chosen:
        try:
            resolve_model(model)
        except NlapError as error:
            raise click.BadParameter(str(error), param_hint="--model") from None
    results: list[dict[str, Any]] = []
    for model in chosen:
        note(f"bench rows: {model}")
        command = [sys.executable, "-m", "nlap_local.benchmarks.batch_cost", "--model", model, "--ks", ks,
                   "--chunks", chunks, "--steps", str(steps), "--repeats", str(repeats)]
        for flag, value in (("--context", context), ("--prefilled", prefilled), ("--completion", completion)):
            if value is not None:
                command += [flag, str(value)]
        results.append(run_json(command, f"model {model!r}"))
    if as_json:
        emit_json({"results": results})
        return
    for r in results:
        best = min(r["prefill_ms_per_token"].values())
        rows = [[k, f"{r['decode_step_ms'][k]:.1f}", r["decode_ms_per_token"][k], f"{r['decode_ms_per_token'][k] / best:.2f}",
                 r["episodes_per_hour_ceiling"][k]] for k in r["decode_step_ms"]]
        emit_table(f"{r['model']}: {r['threads']} threads, {r['context']} tokens held; best prefill {best} ms a token",
                   ["K", "ms a step", "ms a decoded token", "vs a prefilled token", "episodes/h ceiling"], rows)
