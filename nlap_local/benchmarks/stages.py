"""What our modes' staged grammar costs: every stage of the perfect answers, compiled and caught up."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from nlap_local.core.errors import ConfigError


@dataclass(frozen=True)
class AnswerCost:
    """One perfect answer's grammar work: the request's first grammar, then each stage it passed through."""

    task: str
    seed: int
    tokens: int
    first_ms: float  # compiling the request's constraint (once per request; cached by value after)
    compile_ms: tuple[float, ...]  # each later stage's grammar compiled
    replay_ms: tuple[float, ...]  # its matcher caught up with the tokens so far


def perfect_answers(condition: str, tasks: Sequence[str], seeds: Sequence[int],
                    progress: Callable[[str], None] | None = None) -> Iterator[tuple[str, int, Any, str]]:
    """(task, seed, the episode's plan rules, the perfect answer in them) for each task at its first level:
    the oracle's plan on the described centres, written as the perfect-text baseline writes it."""
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.perfect import perfect_plan
    from nlap_local.perception import describe
    from nlap_local.policy.nlap import Planner, PlannerConfig
    from nlap_local.policy.prompts import load_condition

    chosen = load_condition(condition)
    if chosen.anchor == "none" and chosen.matching == "none":
        raise ConfigError(f"Condition '{condition}' uses none of our staged modes, so its grammar has one stage.",
                          hint="Add +anchored or +matching, e.g. cot+anchored+matching.")
    if chosen.loop != "open" or chosen.policy != "nlap":
        raise ConfigError(f"Condition '{condition}' is not a one-shot NLaP plan; the stage bench times those.",
                          hint="Drop +closed or the cap- prefix.")
    writer = Planner(None, PlannerConfig(condition))
    kit = get_bench("kit")
    for task_id in tasks:
        for seed in seeds:
            if progress:
                progress(f"bench stages: {task_id} seed {seed}")
            with kit.open(task_id, kit.levels(task_id)[0], seed) as episode:
                view, privileged = episode.view, episode.privileged
                assert privileged is not None  # the kit's own bench always has it
                description = describe(view, privileged=privileged)
                plan, _ = perfect_plan(privileged, description, view.facts.primitive, "described")
            rules = writer.rules(description, view.facts, view.facts.step_budget)
            assert rules is not None  # the condition uses a staged mode (checked above)
            yield task_id, seed, rules, writer.write(plan, rules)


def answer_cost(llg: Any, tokenizer: Any, task: str, seed: int, rules: Any, text: str) -> AnswerCost:
    """Time the grammar work decoding `text` under `rules` costs, as `backends.guidance.TokenMasker` does it:
    the first constraint compiled; at each token that closes a JSON object, a new stage compiled and its
    matcher caught up with every token so far. Compiling is timed fresh: a sweep's cache hides repeats."""
    from nlap_local.backends.errors import BackendError
    from nlap_local.backends.guidance import catch_up, compile_matcher

    tokens = list(tokenizer.tokenize_str(text))
    clock = time.perf_counter()
    compile_matcher(llg, tokenizer, rules.constraint())
    first = 1000 * (time.perf_counter() - clock)
    compiled, replayed = [], []
    current = None
    for end in range(1, len(tokens) + 1):
        if b"}" not in bytes(tokenizer.decode_bytes(tokens[end - 1: end])):
            continue
        stage = rules.refine(bytes(tokenizer.decode_bytes(tokens[:end])).decode("utf-8", errors="replace"))
        if stage is None or stage == current:
            continue
        current = stage
        clock = time.perf_counter()
        matcher = compile_matcher(llg, tokenizer, stage)
        built = time.perf_counter()
        took_all = catch_up(matcher, tokens[:end])
        replayed.append(1000 * (time.perf_counter() - built))
        compiled.append(1000 * (built - clock))
        if not took_all:
            raise BackendError(f"{task} seed {seed}: stage '{stage.name}' refuses the perfect answer so far: "
                               f"{matcher.get_error()}")
    return AnswerCost(task, seed, len(tokens), first, tuple(compiled), tuple(replayed))


def summary(costs: Sequence[AnswerCost]) -> dict[str, float]:
    """Medians and maxima over the answers (stage counts, per answer) and over every stage (milliseconds)."""
    compiled = [ms for c in costs for ms in c.compile_ms]
    replayed = [ms for c in costs for ms in c.replay_ms]
    stages = [len(c.compile_ms) for c in costs]
    per_answer = [c.first_ms + sum(c.compile_ms) + sum(c.replay_ms) for c in costs]
    return {"answers": len(costs), "stage_count": len(compiled),
            "stages_median": statistics.median(stages), "stages_max": max(stages),
            "first_ms_median": statistics.median(c.first_ms for c in costs),
            "compile_ms_median": statistics.median(compiled) if compiled else 0.0,
            "compile_ms_max": max(compiled, default=0.0),
            "replay_ms_median": statistics.median(replayed) if replayed else 0.0,
            "replay_ms_max": max(replayed, default=0.0),
            "per_answer_ms_median": statistics.median(per_answer), "per_answer_ms_max": max(per_answer)}
