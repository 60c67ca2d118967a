"""`nlap bench stages`: what our modes' grammar stages cost to compile and catch up, on a model's vocabulary."""

from __future__ import annotations

import click

from nlap_local.cli.output import emit_json, emit_table, json_option
from nlap_local.core.progress import note

STAGE_MODEL = "qwen2.5-coder-0.5b-instruct-q4_k_m"  # the largest vocabulary in the catalog (151k tokens)


@click.command("stages")
@click.option("--model", default=STAGE_MODEL, show_default=True,
              help="Catalog id or .gguf file whose vocabulary the grammars compile against (no weights are loaded).")
@click.option("--condition", default="cot+anchored+matching", show_default=True,
              help="A condition with one of our staged modes (+anchored, +matching).")
@click.option("--seeds", type=click.IntRange(1, 50), default=3, show_default=True,
              help="Episodes per task (seeds 0 .. N-1, each task at its first level).")
@click.option("--tasks", "task_ids", multiple=True, help="Only these tasks (repeatable; default: all 17).")
@json_option
def bench_stages(model: str, condition: str, seeds: int, task_ids: tuple[str, ...], as_json: bool) -> None:
    """Write each task's perfect answer in a staged mode (the oracle's plan as the perfect-text baseline
    writes it), then do the grammar work decoding it costs: the request's first grammar compiled, and at
    every token that closes a JSON object the next stage compiled and caught up with the text so far. Prints
    medians and maxima in milliseconds. Runs on the simulator and the tokenizer alone: no model decodes."""
    from nlap_local.backends.guidance import require_llguidance
    from nlap_local.backends.llamacpp import LlamaTokenizer
    from nlap_local.backends.modelref import resolve_model
    from nlap_local.benchmarks.stages import answer_cost, perfect_answers, summary
    from nlap_local.tasks import TASK_IDS, get_task

    tasks = [get_task(t).id for t in task_ids] if task_ids else list(TASK_IDS)
    entry = resolve_model(model)
    answers = list(perfect_answers(condition, tasks, range(seeds), progress=note))  # bad input fails first
    llg = require_llguidance("llama")
    tokenizer = LlamaTokenizer.from_entry(entry)
    try:
        vocabulary = tokenizer.guidance_tokenizer()
        costs = [answer_cost(llg, vocabulary, task, seed, rules, text) for task, seed, rules, text in answers]
    finally:
        tokenizer.close()
    result = summary(costs)
    if as_json:
        emit_json({"model": entry.ref, "condition": condition, "seeds": seeds, "summary": result,
                   "answers": [c.__dict__ for c in costs]})
        return
    emit_table(f"nlap bench stages: {condition}, {entry.ref} vocabulary, {result['answers']} perfect answers "
               f"({result['stage_count']} stages)",
               ["measure", "median", "max"],
               [["stages per answer", f"{result['stages_median']:g}", f"{result['stages_max']:g}"],
                ["first grammar compiled (ms, once per request)", f"{result['first_ms_median']:.1f}", ""],
                ["a stage compiled (ms)", f"{result['compile_ms_median']:.1f}", f"{result['compile_ms_max']:.1f}"],
                ["a stage caught up with the text (ms)", f"{result['replay_ms_median']:.2f}",
                 f"{result['replay_ms_max']:.2f}"],
                ["all grammar work per answer (ms)", f"{result['per_answer_ms_median']:.1f}",
                 f"{result['per_answer_ms_max']:.1f}"]],
               justify={"median": "right", "max": "right"})
