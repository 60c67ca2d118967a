"""`nlap describe`: print an episode exactly as the planner will read it."""

from __future__ import annotations

import click

from nlap_local.cli.output import emit_json, json_option, option_pairs


@click.command("describe")
@click.option("--task", "task_name", required=True, help="Task id, number or alias (e.g. visual_manipulation, 1).")
@click.option("--seed", type=int, default=0, show_default=True, help="Episode seed.")
@click.option("--level", type=click.Choice(["L1", "L2", "L3", "L4"], case_sensitive=False), default=None,
              help="Generalization level (default: the first level the task exists at).")
@click.option("--describer", "describer_name", default="ground_truth", show_default=True,
              help="Describer: ground_truth (simulator truth, the default) or noisy (seeded errors on top).")
@click.option("--option", "-o", "pairs", multiple=True, metavar="KEY=VALUE",
              help="A describer option, repeatable: noisy takes p_texture, p_shape, p_drop (probabilities), "
                   "sigma (position jitter in LLM units), sigma_rotation (degrees) and base; ground_truth "
                   "takes rotation (true/false/auto).")
@click.option("--noise-seed", type=int, default=None, help="Seed of the describer's own errors (default: the episode seed).")
@click.option("--bench", default="kit", show_default=True, help="Episode source: kit (the kit's re-created VIMA-Bench) or vimabench (the original, after `make vimabench`).")
@json_option
def describe(task_name: str, seed: int, level: str | None, describer_name: str, pairs: tuple[str, ...],
             noise_seed: int | None, bench: str, as_json: bool) -> None:
    """Print the episode's description: the prompt, every prompt image's objects and the current scene's
    objects, byte for byte as the planner's prompt shows them. With --json, one JSON document that also
    holds the side maps the LLM never sees (description id -> segmentation id, -> episode object key)."""
    from nlap_local.eval.describe import describe_seed

    done = describe_seed(task_name, seed, level, describer_name, noise_seed=noise_seed, bench=bench,
                         options=option_pairs(pairs, "--option"))
    description = done.description
    if not as_json:
        click.echo(description.to_text())
        return
    emit_json({"task": done.task, "level": done.level, "seed": done.seed, "bench": bench, "describer": describer_name,
               "options": dict(option_pairs(pairs, "--option")), "noise_seed": noise_seed, "text": description.to_text(),
               "description": description.to_dict(),
               "hidden": {"id_to_segm": {str(k): v for k, v in description.id_to_segm.items()},
                          "id_to_key": {str(k): v for k, v in description.id_to_key.items()}}})
