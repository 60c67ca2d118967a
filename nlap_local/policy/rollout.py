"""One episode end to end: sample, build, describe, plan, execute; with a transcript and optional frames."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Generator, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from nlap_local.policy.execute import Outcome, StepRecord, execute
from nlap_local.policy.planner import (
    Planner,
    PlannerConfig,
    PlanResult,
    episode_rules,
    reasoning_mode,
)
from nlap_local.policy.planners import make_planner
from nlap_local.policy.prompts import load_condition

if TYPE_CHECKING:
    import numpy as np

    from nlap_local.backends.protocol import Backend, Completion, GenerationRequest
    from nlap_local.policy.closed_loop import Round


@dataclass(frozen=True)
class EpisodeRun:
    """Everything one episode produced; `frames` are top views before and after each action (if asked)."""

    task: str
    level: str
    seed: int
    description: str
    result: PlanResult
    outcome: Outcome
    seconds: dict[str, float]
    oracle_success: bool | None = None  # perfect-text runs: whether the oracle itself succeeded
    frames: tuple[np.ndarray, ...] = field(default=(), repr=False)
    modes: dict[str, Any] = field(default_factory=dict)  # our modes (Planner.modes_record)
    constraint: dict[str, Any] = field(default_factory=dict)  # how it was enforced (Planner.constraint_record)
    rounds: tuple[Round, ...] = ()  # the closed loop's rounds (open loop: none)

    @property
    def llm_calls(self) -> int:
        """Requests the model answered: one per round, times self-consistency's samples."""
        return sum(len(result.sample_texts) or 1 for result in [r.result for r in self.rounds] or [self.result])

    def to_dict(self) -> dict[str, Any]:
        """The JSON transcript."""
        return {"task": self.task, "level": self.level, "seed": self.seed,
                "prompt": {"system": self.result.prompt.system, "user": self.result.prompt.user},
                "plan": self.result.to_dict(), "outcome": self.outcome.to_dict(),
                "seconds": {k: round(v, 3) for k, v in self.seconds.items()}, "oracle_success": self.oracle_success,
                "modes": self.modes, "constraint": self.constraint,
                **({"rounds": [r.to_dict() for r in self.rounds]} if self.rounds else {})}


@dataclass(frozen=True)
class EpisodeCell:
    """Which episode to run: task, level (None: the task's first), seed and describer."""

    task: str
    level: str | None
    seed: int
    describer: str = "ground_truth"


# An episode as a generator: it yields (planner, requests) once (one request, or N for self-consistency),
# takes their completions (or the backend's exceptions) sent back in order, and returns the EpisodeRun.
# One driver runs it alone, another runs K requests together.
Answers = Sequence["Completion | BaseException"]
EpisodeSteps = Generator[tuple[Planner, tuple["GenerationRequest", ...]], Answers, EpisodeRun]


def episode_steps(cell: EpisodeCell, backend: Backend | None, config: PlannerConfig | None = None, *,
                  frames: bool = False, perfect: str = "oracle") -> EpisodeSteps:
    """Sample, build and describe the episode and render its prompt; yield the request; parse and execute."""
    from nlap_local.perception import describe
    from nlap_local.policy.perfect import (
        described_plan,
        oracle_plan,
        perfect_backend,
        perfect_program_backend,
        perfect_rounds_backend,
    )
    from nlap_local.tasks import get_task

    task = get_task(cell.task)
    level = cell.level or task.levels[0]
    spec = task.sample(cell.seed, level)
    seconds: dict[str, float] = {}
    clock = time.perf_counter()
    with task.build(spec) as episode:
        description = describe(episode, cell.describer)
        seconds["describe"] = time.perf_counter() - clock
        oracle_success = None
        planner = make_planner(backend, config) if backend is not None else None
        if planner is None:
            oracle = oracle_plan(task, spec, description)
            oracle_success = oracle.oracle_success
            if perfect == "described":
                oracle = described_plan(oracle, description)
            condition = load_condition((config or PlannerConfig()).condition)
            if condition.policy == "cap":
                planner = make_planner(perfect_program_backend(oracle), config)
            elif condition.loop == "closed":
                planner = Planner(perfect_rounds_backend(oracle, reasoning_mode(config or PlannerConfig()),
                                                         description), config)
            else:
                mode = reasoning_mode(config or PlannerConfig())
                rules = episode_rules(condition, mode, description, task.id, spec.step_budget)
                planner = Planner(perfect_backend(oracle, mode, rules, description), config)
        shots = [_top(episode)] if frames else []

        def shoot(_: StepRecord) -> None:
            shots.append(_top(episode))

        if planner.condition.loop == "closed":
            from nlap_local.policy.closed_loop import closed_loop_steps

            clock = time.perf_counter()
            result, outcome, rounds = yield from closed_loop_steps(planner, episode, description, task.id,
                                                                   cell.describer, shoot if frames else None)
            # "plan": the model's time over all rounds; "execute": the rest (actions, describing, rendering)
            seconds["plan"] = result.completion.prefill_seconds + result.completion.decode_seconds
            seconds["execute"] = max(0.0, time.perf_counter() - clock - seconds["plan"])
            return EpisodeRun(task.id, level, cell.seed, description.to_text(), result, outcome, seconds,
                              oracle_success, tuple(shots), planner.modes_record(),
                              planner.constraint_record(rounds[0].result.prompt), rounds)
        prompt = planner.render(description, task.id, spec.step_budget)
        clock = time.perf_counter()
        answers = yield planner, planner.requests(prompt)
        result = planner.finish_all(prompt, answers, time.perf_counter() - clock)
        seconds["plan"] = time.perf_counter() - clock
        clock = time.perf_counter()
        outcome = execute(episode, result.plan, description.id_to_body, shoot if frames else None)
        seconds["execute"] = time.perf_counter() - clock
    return EpisodeRun(task.id, level, cell.seed, description.to_text(), result, outcome, seconds, oracle_success,
                      tuple(shots), planner.modes_record(), planner.constraint_record(prompt))


def run_episode(task_id: str, level: str | None, seed: int, backend: Backend | None,
                config: PlannerConfig | None = None, *, describer: str = "ground_truth",
                frames: bool = False, perfect: str = "oracle") -> EpisodeRun:
    """Run one episode. `backend` None plans with the perfect-text backend: the oracle's plan as JSON
    (`perfect` "oracle"), or that plan rewritten with the described centres (`perfect` "described")."""
    steps = episode_steps(EpisodeCell(task_id, level, seed, describer), backend, config, frames=frames,
                          perfect=perfect)
    from nlap_local.backends.protocol import stream_completions

    asked: tuple[Planner, tuple[GenerationRequest, ...]] | EpisodeRun = next(steps)
    while not isinstance(asked, EpisodeRun):  # one round, or one per action in a closed loop
        planner, requests = asked
        answers: dict[int, Completion | BaseException] = {}
        try:
            answers.update(stream_completions(planner.backend, requests))
        except Exception as exc:  # the episode decides: a failed server request is its result, others raise
            answers = {i: answers.get(i, exc) for i in range(len(requests))}
        asked = _advance(steps, [answers[i] for i in range(len(requests))])
    return asked


def run_episodes(jobs: Iterable[tuple[EpisodeCell, PlannerConfig]], backend: Backend, *,
                 frames: bool = False) -> Iterator[tuple[int, EpisodeRun]]:
    """Run episodes of one model, (index in `jobs`, run) in the order they finish. Where the backend
    serves several requests at once (`BatchBackend.sequences` > 1) that many episodes are in flight: each
    is sampled, built and described when a slot is free, waits built for its completion, then executes.
    A closed-loop episode asks again after each action; its next round goes before any new episode."""
    from nlap_local.backends.protocol import stream_completions

    waiting: dict[int, EpisodeSteps] = {}
    owner: list[tuple[int, int]] = []  # this stream's request number -> (episode index, sample number)
    answers: dict[int, list[Completion | BaseException | None]] = {}
    next_rounds: deque[tuple[int, tuple[GenerationRequest, ...]]] = deque()
    todo = iter(enumerate(jobs))

    def ask(index: int, asked: tuple[GenerationRequest, ...]) -> Iterator[GenerationRequest]:
        answers[index] = [None] * len(asked)
        for k, request in enumerate(asked):
            owner.append((index, k))
            yield request

    def requests() -> Iterator[GenerationRequest]:
        while True:
            if next_rounds:
                yield from ask(*next_rounds.popleft())
                continue
            job = next(todo, None)
            if job is None:
                return  # rounds still to come start another stream
            index, (cell, config) = job
            steps = episode_steps(cell, backend, config, frames=frames)
            waiting[index] = steps
            yield from ask(index, next(steps)[1])

    try:
        while True:
            owner.clear()
            for number, answer in stream_completions(backend, requests()):
                index, k = owner[number]
                answers[index][k] = answer
                if all(a is not None for a in answers[index]):
                    got = answers.pop(index)
                    step = _advance(waiting[index], [a for a in got if a is not None])
                    if isinstance(step, EpisodeRun):
                        del waiting[index]
                        yield index, step
                    else:
                        next_rounds.append((index, step[1]))
            if not next_rounds:
                break
    finally:
        for steps in waiting.values():
            steps.close()  # an error or a stop: leave no PyBullet world open


def _advance(steps: EpisodeSteps, answers: Answers) -> tuple[Planner, tuple[GenerationRequest, ...]] | EpisodeRun:
    """Send a round's answers: the episode's next round (closed loop), or its finished run."""
    try:
        return steps.send(answers)
    except StopIteration as done:
        run: EpisodeRun = done.value
        return run


def _top(episode: Any) -> Any:
    return episode.world.render("top").rgb
