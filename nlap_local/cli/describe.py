"""`nlap describe`: print an episode exactly as the planner will read it."""

from __future__ import annotations

import click

from nlap_local.cli.output import emit_json, json_option


def _options(pairs: tuple[str, ...]) -> dict[str, object]:
    out: dict[str, object] = {}
    for pair in pairs:
        key, eq, value = pair.partition("=")
        if not eq or not key.strip():
            raise click.BadParameter(f"expected KEY=VALUE, got {pair!r}", param_hint="--option")
        out[key.strip()] = value
    return out


@click.command("describe")
@click.option("--task", "task_name", required=True, help="Task id, number or alias (e.g. visual_manipulation, 1).")
@click.option("--seed", type=int, default=0, show_default=True, help="Episode seed.")
@click.option("--level", type=click.Choice(["L1", "L2", "L3", "L4"], case_sensitive=False), default=None,
              help="Generalization level (default: the first level the task exists at).")
@click.option("--describer", "describer_name", default="ground_truth", show_default=True,
              help="Describer: ground_truth (simulator truth, the default) or noisy (seeded errors on top).")
@click.option("--option", "-o", "option_pairs", multiple=True, metavar="KEY=VALUE",
              help="A describer option, repeatable: noisy takes p_texture, p_shape, p_drop (probabilities), "
                   "sigma (position jitter in LLM units), sigma_rotation (degrees) and base; ground_truth "
                   "takes rotation (true/false/auto).")
@click.option("--noise-seed", type=int, default=None, help="Seed of the describer's own errors (default: the episode seed).")
@json_option
def describe(task_name: str, seed: int, level: str | None, describer_name: str, option_pairs: tuple[str, ...],
             noise_seed: int | None, as_json: bool) -> None:
    """Print the episode's description: the prompt, every prompt image's objects and the current scene's
    objects, byte for byte as the planner's prompt shows them. With --json, one JSON document that also
    holds the side maps the LLM never sees (description id -> simulator body, -> episode object key)."""
    from nlap_local.perception.golden import describe_seed

    done = describe_seed(task_name, seed, level, describer_name, noise_seed=noise_seed, **_options(option_pairs))
    description = done.description
    if not as_json:
        click.echo(description.to_text())
        return
    emit_json({"task": done.task, "level": done.level, "seed": done.seed, "describer": describer_name,
               "options": dict(_options(option_pairs)), "noise_seed": noise_seed, "text": description.to_text(),
               "description": description.to_dict(),
               "hidden": {"id_to_body": {str(k): v for k, v in description.id_to_body.items()},
                          "id_to_key": {str(k): v for k, v in description.id_to_key.items()}}})
