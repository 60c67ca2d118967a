"""`nlap episode`: one episode through the NLaP planner, with the prompt, the raw output and the outcome."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from nlap_local.cli.output import emit_json, emit_table, json_option, option_pairs

PERFECT = "perfect-text"  # the name `nlap eval` uses too
PERFECT_NAMES = (PERFECT, "perfect_text", "perfect")


@click.command("episode")
@click.option("--task", "task_name", required=True, help="Task id, number or alias.")
@click.option("--seed", type=int, default=0, show_default=True, help="Episode seed.")
@click.option("--level", type=click.Choice(["L1", "L2", "L3", "L4"], case_sensitive=False), default=None,
              help="Generalization level (default: the task's first level).")
@click.option("--model", "model_id", default=None,
              help=f"Catalog model id (default: the kit's default model); a reference: a .gguf file, a Hugging Face folder, openai:http://HOST:PORT/v1#NAME, ollama/NAME or llama-server[:PORT]/NAME; or "
                   f"'{PERFECT}' for the oracle's plan "
                   "written as model text (the perfect-text ceiling).")
@click.option("--backend", default=None, help="Backend for the model (default: the catalog entry's first).")
@click.option("--condition", default="cot", show_default=True,
              help="Prompt condition: cot, no_cot, zero_shot; add our modes with +: +anchored, +anchored-point, "
              "+matching, +matching-first, +scN, +closed (e.g. cot+anchored+matching); cap-cot, cap-no_cot: code as policies "
              "(ours).")
@click.option("--example", default=None,
              help="Whose example to show: 'same_task' or a task id (default: the paper's table).")
@click.option("--reasoning-mode", type=click.Choice(["field", "prefix"]), default=None,
              help="Reasoning as the first JSON field, or free text before the JSON (default: the condition's).")
@click.option("--describer", default="ground_truth", show_default=True,
              help="Describer: a name, or a label with options (noisy:p_shape=0.2).")
@click.option("--describer-option", "-o", "describer_options", multiple=True, metavar="KEY=VALUE",
              help="An option of the describer, repeatable (noisy: p_texture, p_shape, p_drop, sigma, ...).")
@click.option("--bench", default="kit", show_default=True, help="Episode source: kit (the kit's re-created VIMA-Bench) or vimabench (the original, after `make vimabench`).")
@click.option("--max-tokens", type=click.IntRange(1, 32768), default=None,
              help="Completion token limit (default: the model's catalog [decoding]).")
@click.option("--temperature", type=click.FloatRange(0), default=None, help="Sampling temperature; 0 is greedy.")
@click.option("--top-p", type=click.FloatRange(0, 1, min_open=True), default=None, help="Nucleus sampling mass.")
@click.option("--top-k", type=click.IntRange(0), default=None, help="Top-k cut (0: none).")
@click.option("--sampling-seed", type=click.IntRange(0), default=None, help="Seed of the sampler (temperature > 0).")
@click.option("--save", "save_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for a JSON transcript and a GIF (top view before and after each action).")
@json_option
def episode(task_name: str, seed: int, level: str | None, model_id: str | None, backend: str | None,
            condition: str, example: str | None, reasoning_mode: str | None, describer: str,
            describer_options: tuple[str, ...], bench: str,
            max_tokens: int | None, temperature: float | None, top_p: float | None, top_k: int | None,
            sampling_seed: int | None, save_dir: Path | None, as_json: bool) -> None:
    """Run one episode: describe the scene, prompt the model, parse and map its plan, execute it.

    Decoding settings start from the model's catalog [decoding]; the flags override them.
    """
    from nlap_local.backends.catalog import DEFAULT_MODEL
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.decoding import merge
    from nlap_local.eval.rollout import run_episode
    from nlap_local.perception import describer_spec
    from nlap_local.policy.nlap import PlannerConfig
    from nlap_local.policy.prompts import SAME_TASK, load_condition

    source = get_bench(bench)
    task = source.canonical(task_name)
    load_condition(condition)  # wrong names fail before any model loads
    label = describer_spec(describer, option_pairs(describer_options, "--describer-option")).label
    if example not in (None, SAME_TASK):
        example = source.canonical(example)
    sampling = merge(None if model_id in PERFECT_NAMES else model_id or DEFAULT_MODEL,
                     {"max_tokens": max_tokens, "temperature": temperature, "top_p": top_p, "top_k": top_k,
                      "seed": sampling_seed})
    config = PlannerConfig(condition, example, reasoning_mode, sampling)
    model = _backend(model_id, backend, condition)
    try:
        run = run_episode(task, level.upper() if level else None, seed, model, config, describer=label,
                          bench=bench, frames=save_dir is not None)
    finally:
        if model is not None:
            model.close()
    files = _save(run, save_dir, model_id or "", config) if save_dir else []
    if as_json:
        emit_json({**run.to_dict(), "files": [str(p) for p in files]})
        return
    _print(run, files)


def _backend(model_id: str | None, backend: str | None, condition: str) -> Any:
    if model_id in PERFECT_NAMES:
        return None
    from nlap_local.backends.factory import load_backend
    from nlap_local.backends.options import LocalOptions
    from nlap_local.policy.policies import context_window

    window = context_window([condition])
    return load_backend(model_id, backend, options=LocalOptions(n_ctx=window) if window else None)


def _save(run: Any, folder: Path, model_id: str, config: Any) -> list[Path]:
    from nlap_local import __version__
    from nlap_local.eval.transcript import save_run

    completion = run.result.completion
    provenance = {"model": model_id or completion.model, "backend": completion.backend,
                  "condition": config.condition, "example": run.result.prompt.example_task,
                  "template_hash": run.result.prompt.template_hash, "package_version": __version__}
    return save_run(run, folder, provenance)


def _print(run: Any, files: list[Path]) -> None:
    prompt, completion, plan = run.result.prompt, run.result.completion, run.result.plan
    click.echo("=== SYSTEM ===\n" + prompt.system + "\n\n=== USER ===\n" + prompt.user)
    click.echo("\n=== RAW OUTPUT ===\n" + completion.text)
    if plan.error:
        click.echo(f"\n(no valid plan: {plan.error})")
    rows = [[s.index + 1, s.planned.action_type, s.planned.target_object_id, round(s.planned.rotation),
             f"({s.planned.start.x:.0f}, {s.planned.start.y:.0f})", f"({s.planned.end.x:.0f}, {s.planned.end.y:.0f})",
             f"({s.action.start.x:.3f}, {s.action.start.y:.3f}) -> ({s.action.end.x:.3f}, {s.action.end.y:.3f})",
             ", ".join(s.issues) or "-", ", ".join(s.moved) or "-"] for s in run.outcome.steps]
    emit_table("actions", ["#", "type", "target", "rot", "from", "to", "table (m)", "issues", "moved"], rows)
    outcome = run.outcome
    verdict = "SUCCESS" if outcome.success else f"FAILED ({outcome.reason})"
    click.echo(f"outcome: {verdict}: {outcome.detail}")
    click.echo(f"tokens: prompt {completion.prompt_tokens}, completion {completion.completion_tokens} "
               f"({completion.finish_reason}); prefill {completion.prefill_seconds:.2f} s, decode "
               f"{completion.decode_seconds:.2f} s; " + ", ".join(f"{k} {v:.2f} s" for k, v in run.seconds.items()))
    for path in files:
        click.echo(f"saved {path}")
