"""`nlap bench throughput`: model episodes per hour as K episodes decode together, per model, against K = 1."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import click

from nlap_local.backends.options import SPECULATE_MOST
from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.progress import note

MODELS = ("smollm2-135m-instruct-q4_1", "qwen2.5-coder-0.5b-instruct-q4_k_m", "qwen2.5-coder-1.5b-instruct-q4_k_m")
NO_RAW = ("qwen2.5-coder-1.5b-instruct-q4_k_m",)  # its raw replay would double an hour-long benchmark


def _ks(text: str) -> list[int]:
    try:
        ks = sorted({int(k) for k in text.split(",")})
    except ValueError:
        raise click.BadParameter(f"a comma-separated list of integers, not {text!r}") from None
    if not ks or ks[0] < 1 or ks[-1] > 64:
        raise click.BadParameter("each K must be 1 .. 64")
    return ks


@click.command("throughput")
@click.option("--model", "models", multiple=True, help=f"Catalog ids or .gguf files (repeatable; default: {', '.join(MODELS)}).")
@click.option("--parallel", "parallel", default="1,2,4,8", show_default=True, help="The K values, comma-separated.")
@click.option("--episodes", type=click.IntRange(1), default=16, show_default=True,
              help="The first model episodes of the sweep (reproduce-small unless --config).")
@click.option("--repeats", type=click.IntRange(1), default=1, show_default=True,
              help="Passes over the slice in each process, the raw replay after each kit pass (medians are "
                   "shown): kit / raw then compares passes minutes apart, not a whole run's drift.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Sweep TOML whose first model episodes form the slice.")
@click.option("--no-raw-for", "no_raw", multiple=True, default=NO_RAW, show_default=True,
              help="Models timed without the raw llama.cpp replay (repeatable).")
@click.option("--batch-invariant", "modes", flag_value="invariant", multiple=True,
              help="Measure the batch-invariant mode (fixed-shape steps).")
@click.option("--fast", "modes", flag_value="fast", multiple=True,
              help="Measure the default mode; give both flags to measure both, each against its own K = 1.")
@click.option("--speculate", type=click.IntRange(0, SPECULATE_MOST), default=0, show_default=True,
              help="Also measure each mode with speculation: up to N guessed tokens a step, looked up in each "
                   "episode's prompt and output (modes lookupN and invariant-lookupN; no raw replay).")
@click.option("--save", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Keep each result here as <model>-k<K>[-<mode>][-r<repeats>].json; a result already there is "
                   "reused, so an interrupted benchmark resumes (delete the folder to measure again).")
@json_option
def bench_throughput(models: tuple[str, ...], parallel: str, episodes: int, repeats: int, config_path: Path | None,
                     modes: tuple[str, ...], speculate: int, no_raw: tuple[str, ...], save: Path | None,
                     as_json: bool) -> None:
    """For each model, mode and K, `nlap bench episode --parallel K` in its own process (so peak RSS is that
    run's): the slice's wall time with K episodes in flight, model episodes per hour, the speed-up over
    K = 1 of the default mode, kit wall / raw llama.cpp on the same K-slot schedule, how many texts differ
    from K = 1's in the same mode without guesses, the rows that were padding and guesses (and the share of
    guesses kept), and peak RSS. One pass each; run it alone on the machine (under the shared lock)."""
    ks = _ks(parallel)
    chosen = []
    for mode in dict.fromkeys(modes or ("fast",)):
        chosen += [mode, *([_guessing(mode, speculate)] if speculate else [])]
    results: list[dict[str, Any]] = []
    for model in models or MODELS:
        for mode in chosen:
            for k in ks:
                results.append(_measure(model, k, episodes, repeats, config_path, model not in no_raw, mode, save))
    if as_json:
        emit_json({"results": results})
        return
    base = {(r["model"], _mode(r)): r for r in results if r["parallel"] == 1}
    rows = []
    for r in results:
        # texts against K = 1 of the same mode without guesses: batch-invariant, guessing changes none
        one = base.get((r["model"], "invariant" if r.get("batch_invariant") else "fast"))
        fastest = base.get((r["model"], "fast")) or one
        speedup = f"{r['episodes_per_hour'] / fastest['episodes_per_hour']:.2f}x" if fastest else ""
        padding, draft = r.get("row_shares", {}).get("padding"), r.get("row_shares", {}).get("draft")
        kept = f" ({r['drafts_accepted'] / max(1, r['rows']['draft']):.0%} kept)" if draft else ""
        rows.append([r["model"], _mode(r), r["parallel"], f"{r['wall_s']:.1f}", f"{r['episodes_per_hour']:.0f}",
                     speedup, f"{r['completion_tokens_per_s']:.1f}",
                     f"{r['wall_over_raw']:.3f}" if "wall_over_raw" in r else "",
                     f"{r['wall_s'] - r['raw_s']:.1f}" if "raw_s" in r else "",
                     f"{r['scene_s']:.1f}" if "scene_s" in r else "",
                     f"{r['solved']}/{r['episodes']}" if "solved" in r else "", _differing(r, one),
                     f"{padding:.0%}" if padding is not None else "", f"{draft:.0%}{kept}" if draft else "",
                     f"{r['peak_rss_mb']:.0f}"])
    emit_table(f"nlap bench throughput: the first {episodes} model episodes, K in flight",
               ["model", "mode", "K", "wall s", "episodes/h", "vs fast K=1", "completion tok/s", "kit/raw", "kit - raw s",
                "scenes s", "solved",
                "outputs != K=1", "padding rows", "guessed rows", "peak RSS MB"], rows)


def _guessing(mode: str, speculate: int) -> str:
    """The mode `mode` with `speculate` guessed tokens a step."""
    return f"lookup{speculate}" if mode == "fast" else f"{mode}-lookup{speculate}"


def _mode(result: dict[str, Any]) -> str:
    mode = "invariant" if result.get("batch_invariant") else "fast"
    return _guessing(mode, result["speculate"]) if result.get("speculate") else mode


def _differing(result: dict[str, Any], one: dict[str, Any] | None) -> str:
    """How many of the slice's raw outputs differ from the K = 1 run's (batched rounding)."""
    if one is None or "outputs" not in result or "outputs" not in one:
        return ""
    mine, theirs = result["outputs"], one["outputs"]
    return f"{sum(mine[c] != theirs.get(c) for c in mine)}/{len(mine)}"


def _measure(model: str, k: int, episodes: int, repeats: int, config_path: Path | None, raw: bool, mode: str,
             save: Path | None) -> dict[str, Any]:
    """One (model, K, mode) in its own `nlap bench episode` process; mode: fast, invariant, lookupN or
    invariant-lookupN."""
    from nlap_local.backends.modelref import model_slug

    name = f"{model_slug(model)}-k{k}{'' if mode == 'fast' else '-' + mode}{f'-r{repeats}' if repeats > 1 else ''}"
    saved = save / f"{name}.json" if save else None
    if saved is not None and saved.is_file():
        note(f"bench throughput: {model} K={k}: reusing {saved}")
        result: dict[str, Any] = json.loads(saved.read_text(encoding="utf-8"))
        return result
    command = [sys.executable, "-m", "nlap_local", "bench", "episode", "--model", model, "--episodes", str(episodes),
               "--repeats", str(repeats), "--parallel", str(k), "--raw" if raw else "--no-raw", "--json",
               *(["--batch-invariant"] if mode.startswith("invariant") else []),
               *(["--speculate", mode.rpartition("lookup")[2]] if "lookup" in mode else [])]
    if config_path:
        command += ["--config", str(config_path)]
    note(f"bench throughput: {model} K={k}{'' if mode == 'fast' else ' ' + mode} ...")
    done = subprocess.run(command, stdout=subprocess.PIPE, text=True, check=False)
    if done.returncode != 0:
        raise click.ClickException(f"nlap bench episode --model {model} --parallel {k} failed "
                                   f"(exit {done.returncode}); its messages are above.")
    result = json.loads(done.stdout)
    if saved is not None:
        saved.parent.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result
