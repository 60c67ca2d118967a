"""Prefix reuse over a whole sweep, from its prompts alone: tokens a backend evaluates in run order vs the floor."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.protocol import common_prefix_length
from nlap_local.eval.sweep import Cell, SweepConfig, cells


@dataclass(frozen=True)
class ReuseCount:
    """Prompt tokens over a sequence of requests: all of them, and those evaluated (not reused)."""

    total: int
    evaluated: int

    @property
    def ratio(self) -> float:
        return self.evaluated / self.total if self.total else 0.0


def in_order(prompts: Sequence[Sequence[int]]) -> ReuseCount:
    """What a backend that keeps its last prompt's KV state evaluates: all but the prefix shared with the
    previous prompt (and always the last token, as LlamaCppBackend does). The previous completion's tokens
    never match a next prompt (it ends in an end-of-turn token), so prompts alone decide."""
    evaluated, previous = 0, ()  # type: tuple[int, Sequence[int]]
    for prompt in prompts:
        evaluated += len(prompt) - min(common_prefix_length(previous, prompt), len(prompt) - 1)
        previous = prompt
    return ReuseCount(sum(len(p) for p in prompts), evaluated)


def floor(prompts: Sequence[Sequence[int]]) -> ReuseCount:
    """The fewest tokens any prefix cache could evaluate: the node count of the prompts' token trie (in
    sorted order, each prompt adds what it does not share with its sorted predecessor)."""
    ordered = sorted(tuple(p) for p in prompts)
    nodes = sum(len(p) - common_prefix_length(q, p) for q, p in zip([(), *ordered[:-1]], ordered, strict=True))
    return ReuseCount(sum(len(p) for p in prompts), nodes)


def sweep_prompts(config: SweepConfig, model: str, tokenize: Callable[[Any], list[int]],
                  order: Callable[[SweepConfig], list[Cell]] = cells,
                  progress: Callable[[str], None] | None = None) -> list[list[int]]:
    """The prompt tokens of every model episode of `config`, in `order` (default: the run order)."""
    from nlap_local.backends.protocol import GenerationRequest
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.decoding import merge
    from nlap_local.perception import describe
    from nlap_local.policy.nlap import PlannerConfig
    from nlap_local.policy.policies import make_policy

    chosen = [c for c in order(replace(config, models=(model,))) if c.model == model]
    out = []
    for i, cell in enumerate(chosen):
        if progress and i % 20 == 0:
            progress(f"bench reuse: prompt {i + 1}/{len(chosen)}")
        with get_bench(cell.bench).open(cell.task, cell.level, cell.seed) as episode:
            description = describe(episode.view, cell.describer, privileged=episode.privileged)
            facts = episode.view.facts
        planner = make_policy(PlannerConfig(cell.condition, sampling=merge(model, config.decoding)),
                              _NoBackend()).planner
        prompt = planner.render(description, facts)
        out.append(tokenize(GenerationRequest(prompt.messages(), prompt.constraint, planner.config.sampling)))
    return out


def condition_major(config: SweepConfig) -> list[Cell]:
    """The earlier run order (per model: condition, task, level, describer, seed), for comparison."""
    from nlap_local.eval.sweep import task_levels

    return [Cell(task, level, seed, model, condition, describer, bench)
            for model in config.models for condition in config.conditions for describer in config.describers
            for bench in config.benches for task in config.tasks for level in task_levels(task, config.levels, bench)
            for seed in config.seeds]


class _NoBackend:
    """Rendering needs no model; a planner must still be given a backend."""

    name = model_id = model_sha256 = ""
    capabilities = Capabilities()

    def generate(self, request: Any) -> Any:
        raise RuntimeError("prompts are only rendered here, never generated")

    def close(self) -> None:
        """Nothing to free."""
