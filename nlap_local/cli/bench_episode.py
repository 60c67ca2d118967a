"""`nlap bench episode`: kit wall time per episode against raw llama.cpp doing the same token work."""

from __future__ import annotations

from pathlib import Path

import click

from nlap_local.backends.options import SPECULATE_MOST
from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.progress import note


@click.command("episode")
@click.option("--model", default=None, help="Catalog id or .gguf file of a llama.cpp model (default: the kit's default).")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Sweep TOML whose model episodes are timed, in its run order (default: the reproduce-small sweep).")
@click.option("--episodes", type=int, default=8, show_default=True, help="How many of the sweep's model episodes.")
@click.option("--repeats", type=int, default=3, show_default=True, help="Passes over them (medians are shown).")
@click.option("--fast-forward/--no-fast-forward", default=True, show_default=True,
              help="Decode tokens the grammar forces as one batch (the backend's default); off, the kit takes "
                   "one step per token, as the raw replay does.")
@click.option("--parallel", type=click.IntRange(1, 64), default=None,
              help="Throughput mode: K episodes in flight, decoded together (1: one after another); the whole "
                   "slice is timed and raw llama.cpp replays its token work through the same K-slot schedule.")
@click.option("--batch-invariant", is_flag=True,
              help="With --parallel: decode in the batch-invariant mode (fixed-shape steps; the raw replay too).")
@click.option("--speculate", type=click.IntRange(0, SPECULATE_MOST), default=0, show_default=True,
              help="With --parallel: decode up to N guessed tokens a step, looked up in each episode's own prompt "
                   "and output, kept where the model picks them (no raw replay).")
@click.option("--raw/--no-raw", default=True, show_default=True,
              help="With --parallel: also time the raw llama.cpp replay (doubles the bench's time).")
@click.option("--profile", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write a cProfile of the first pass's kit episodes here and list its top functions.")
@json_option
def bench_episode(model: str | None, config_path: Path | None, episodes: int, repeats: int, fast_forward: bool,
                  parallel: int | None, batch_invariant: bool, speculate: int, raw: bool, profile: Path | None,
                  as_json: bool) -> None:
    """Run a sweep's first model episodes through the kit (simulate, describe, prompt, generate under the
    grammar, parse, execute, store) and replay each one's token work on raw llama.cpp: the same GGUF, the
    same prompt tokens and prefix reuse, the same number of greedy steps, no kit code. Reports kit wall
    time / raw LLM time (target <= 1.10). Run it alone on the machine (under the shared lock).
    """
    from nlap_local.backends.catalog import DEFAULT_MODEL
    from nlap_local.benchmarks.episode import measure
    from nlap_local.core.paths import REPO_DIR
    from nlap_local.eval.sweep import load_sweep

    if episodes < 1 or repeats < 1:
        raise click.BadParameter("--episodes and --repeats must be at least 1")
    config = load_sweep(config_path or REPO_DIR / "configs" / "reproduce-small.toml")
    if (batch_invariant or speculate) and parallel is None:
        raise click.BadParameter("the batch-invariant mode and speculation are measured in throughput mode: "
                                 "add --parallel K")
    if parallel is not None:
        if profile:
            raise click.BadParameter("--profile times episodes one at a time; leave out --parallel")
        _throughput(config, model or DEFAULT_MODEL, episodes, repeats, parallel, fast_forward, batch_invariant,
                    speculate, raw, as_json)
        return
    result = measure(config, model or DEFAULT_MODEL, episodes, repeats, fast_forward=fast_forward,
                     profile=profile, progress=note)
    if as_json:
        emit_json(result)
        return
    columns = ["task", "cond", "seed", "prompt", "evaluated", "completion", "forced", "kit wall s", "in LLM s",
               "rest s", "raw LLM s", "wall/raw"]
    emit_table(f"nlap bench episode: {result['model']}, {result['threads']} threads (median of {repeats} passes, fast-forward {'on' if fast_forward else 'off'})",
               columns, [[r["task"], r["condition"], r["seed"], r["prompt_tokens"], r["evaluated"],
                          r["completion_tokens"], r["forced"], r["wall_s"], r["llm_s"], r["rest_s"], r["raw_s"],
                          r["wall_over_raw"]] for r in result["rows"]])
    m = result["median"]
    summary = [["kit wall (all episodes)", f"{m['wall_s']:.2f} s"], ["inside the LLM", f"{m['llm_s']:.2f} s"],
               ["rest of the kit", f"{m['rest_s']:.2f} s ({100 * m['rest_share']:.1f} %)"],
               ["raw llama.cpp", f"{m['raw_s']:.2f} s"], ["kit LLM / raw", f"{m['llm_over_raw']:.3f}"],
               ["kit wall / raw (target <= 1.10)", f"{m['wall_over_raw']:.3f}"],
               ["prompt tokens evaluated / total", f"{result['prompt_tokens_evaluated']} / {result['prompt_tokens']}"],
               ["model load (apart)", f"{result['load_s']} s"], ["peak RSS (kit + raw contexts)",
                                                                f"{result['peak_rss_mb']} MB"]]
    summary.append(["kit wall / raw per pass", ", ".join(f"{v:.3f}" for v in result["wall_over_raw_per_pass"])])
    emit_table("Totals (sums of the per-episode medians)", ["", "value"], summary, justify={"value": "right"})
    if "profile" in result:
        emit_table(f"Top functions by own time (first pass; {result['profile']['file']})",
                   ["function", "calls", "own s", "cumulative s"],
                   [[f["function"], f["calls"], f["tottime_s"], f["cumtime_s"]] for f in result["profile"]["top"]])


def _throughput(config: object, model: str, episodes: int, repeats: int, parallel: int, fast_forward: bool,
                invariant: bool, speculate: int, raw: bool, as_json: bool) -> None:
    from nlap_local.benchmarks.episode import measure_parallel

    result = measure_parallel(config, model, episodes, repeats, parallel,  # type: ignore[arg-type]
                              fast_forward=fast_forward, invariant=invariant, speculate=speculate, raw=raw,
                              progress=note)
    if as_json:
        emit_json(result)
        return
    rows = [["episodes in flight", str(parallel)], ["slice wall (median)", f"{result['wall_s']:.2f} s"],
            ["per pass", ", ".join(f"{w:.2f}" for w in result["wall_per_pass"])],
            ["model episodes per hour", f"{result['episodes_per_hour']:.1f}"],
            ["completion tokens per second", f"{result['completion_tokens_per_s']:.1f}"],
            ["prompt tokens evaluated / total", f"{result['prompt_tokens_evaluated']} / {result['prompt_tokens']}"],
            ["completion tokens (forced)", f"{result['completion_tokens']} ({result['forced_tokens']})"],
            ["episodes solved", f"{result['solved']} / {result['episodes']}"],
            ["scenes built, described and executed (between steps)", f"{result['scene_s']:.2f} s"]]
    if result["rows"]:
        rows.append(["rows decoded: prefill / decode / padding / draft", " / ".join(
            f"{result['rows'][k]} ({result['row_shares'][k]:.0%})" for k in ("prefill", "decode", "padding", "draft"))])
    if speculate:
        rows.append(["draft rows kept", f"{result['drafts_accepted']} of {result['rows'].get('draft', 0)}"])
    if "raw_s" in result:
        rows += [["raw llama.cpp, same schedule", f"{result['raw_s']:.2f} s"],
                 ["raw per pass", ", ".join(f"{r:.2f}" for r in result["raw_per_pass"])],
                 ["kit wall / raw (target <= 1.10)", f"{result['wall_over_raw']:.3f}"]]
    rows += [["model load (apart)", f"{result['load_s']} s"], ["peak RSS", f"{result['peak_rss_mb']} MB"]]
    emit_table(f"nlap bench episode: {result['model']}, {result['episodes']} episodes, {result['threads']} threads "
               f"({repeats} pass(es), fast-forward {'on' if fast_forward else 'off'}"
               f"{', batch-invariant' if invariant else ''}{f', {speculate} guesses a step' if speculate else ''})",
               ["", "value"], rows,
               justify={"value": "right"})
