"""`nlap bench backends`: decode and prefill speed, free vs constrained, prefix reuse and peak RSS per model."""

from __future__ import annotations

import json
import subprocess
import sys

import click

from nlap_local.backends.ids import LOCAL_BACKENDS
from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.progress import note


@click.command("backends")
@click.option("--model", "models", multiple=True, help="Catalog ids or .gguf files (default: every cached model).")
@click.option("--backend", "backends", multiple=True, type=click.Choice(LOCAL_BACKENDS), help="Default: every local one.")
@click.option("--tokens", default=96, show_default=True, help="Tokens to generate per run.")
@click.option("--repeats", default=3, show_default=True, help="Runs per setting (the median is shown).")
@json_option
def backends(models: tuple[str, ...], backends: tuple[str, ...], tokens: int, repeats: int, as_json: bool) -> None:
    """Benchmark the local backends, one process per model and backend, one after another.

    Constrained decoding is timed as the backend runs it (llama.cpp: tokens the grammar forces are
    decoded as one batch, so it can beat free decoding) and, where fast-forward exists, one step per
    token: that ratio is the cost of the grammar masks alone.

    Run it alone on the machine (under the shared lock): a second inference process halves both.
    """
    from nlap_local.backends import fetch
    from nlap_local.backends.catalog import load_catalog
    from nlap_local.backends.modelref import resolve_model

    entries = [resolve_model(m) for m in models] if models else [
        e for e in load_catalog().values() if fetch.cache_state(e).status == "verified"]
    rows = []
    for entry in entries:
        for backend in backends or LOCAL_BACKENDS:
            if backend not in entry.backends:
                continue
            note(f"bench {entry.ref} on {backend}")
            command = [sys.executable, "-m", "nlap_local.benchmarks.backends", "--model", entry.ref, "--backend", backend,
                       "--tokens", str(tokens), "--repeats", str(repeats)]
            done = subprocess.run(command, capture_output=True, text=True, check=False)
            lines = done.stdout.strip().splitlines()
            rows.append(json.loads(lines[-1]) if lines else
                        {"model": entry.ref, "backend": backend, "error": done.stderr.strip()[-300:]})
    if as_json:
        emit_json({"tokens": tokens, "repeats": repeats, "results": rows})
        return
    columns = ["model", "backend", "prefill tok/s", "decode free", "constrained", "ratio", "constrained, step by step",
               "ratio", "prefix saved", "peak RSS MB", "load s"]
    table = [[r["model"], r["backend"], *(["error: " + r["error"]] + [""] * 8 if "error" in r else [
        r["prefill_tok_s"], r["decode_free_tok_s"], r["decode_constrained_tok_s"], r["constrained_ratio"],
        r["decode_constrained_stepwise_tok_s"], r["stepwise_ratio"],
        f'{r["reuse_saved_tokens"]}/{r["reuse_prompt_tokens"]}', r["peak_rss_mb"], r["load_s"]])] for r in rows]
    emit_table(f"Backends ({tokens} tokens, median of {repeats})", columns, table)
