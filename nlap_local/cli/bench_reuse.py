"""`nlap bench reuse`: prompt tokens evaluated / total over a sweep's run order, against the floor."""

from __future__ import annotations

from pathlib import Path

import click

from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.progress import note


@click.command("reuse")
@click.option("--model", default=None, help="Catalog id or .gguf file whose tokenizer counts the tokens (default: the kit's default).")
@click.option("--config", "config_paths", multiple=True, type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Sweep TOML (repeatable; default: configs/reproduce-small.toml and configs/reproduce.toml).")
@json_option
def bench_reuse(model: str | None, config_paths: tuple[Path, ...], as_json: bool) -> None:
    """Render every model prompt of a sweep (no model runs: the GGUF's tokenizer only) and count the prompt
    tokens llama.cpp evaluates with the kit's run order and its one-prompt prefix reuse, against the
    fewest any prefix cache could evaluate (the prompts' token trie) and the earlier condition-major
    order. Target: evaluated / total <= 1/3. A real sweep's records give the same count
    (`nlap eval` prints it)."""
    from nlap_local.backends.catalog import DEFAULT_MODEL
    from nlap_local.backends.llamacpp import LlamaTokenizer
    from nlap_local.backends.modelref import resolve_model
    from nlap_local.benchmarks.reuse import condition_major, floor, in_order, sweep_prompts
    from nlap_local.core.paths import REPO_DIR
    from nlap_local.eval.sweep import load_sweep

    entry = resolve_model(model or DEFAULT_MODEL)
    paths = config_paths or (REPO_DIR / "configs" / "reproduce-small.toml", REPO_DIR / "configs" / "reproduce.toml")
    configs = [(path, load_sweep(path)) for path in paths]  # a bad sweep file fails before any model file opens
    tokenizer = LlamaTokenizer.from_entry(entry)
    rows = []
    try:
        for path, config in configs:
            note(f"bench reuse: {path.name}")
            prompts = sweep_prompts(config, entry.ref, tokenizer.tokenize_prompt, progress=note)
            earlier = sweep_prompts(config, entry.ref, tokenizer.tokenize_prompt, order=condition_major)
            run, best, old = in_order(prompts), floor(prompts), in_order(earlier)
            rows.append({"sweep": path.name, "episodes": len(prompts), "prompt_tokens": run.total,
                         "evaluated": run.evaluated, "ratio": round(run.ratio, 4), "floor": best.evaluated,
                         "floor_ratio": round(best.ratio, 4), "condition_major_ratio": round(old.ratio, 4)})
    finally:
        tokenizer.close()
    if as_json:
        emit_json({"model": entry.ref, "target": 1 / 3, "results": rows})
        return
    emit_table(f"nlap bench reuse: prompt tokens evaluated / total ({entry.ref} tokenizer)",
               ["sweep", "model episodes", "prompt tokens", "evaluated", "run order", "floor (any cache)",
                "condition-major"],
               [[r["sweep"], r["episodes"], r["prompt_tokens"], r["evaluated"], f"{r['ratio']:.3f}",
                 f"{r['floor_ratio']:.3f}", f"{r['condition_major_ratio']:.3f}"] for r in rows])
