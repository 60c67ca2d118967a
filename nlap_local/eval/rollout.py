"""One episode end to end: open it from its bench, describe, let the policy plan and act; with a transcript."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Generator, Iterable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from nlap_local.policy.nlap import Planner, PlannerConfig, PlanResult
from nlap_local.policy.policies import make_policy
from nlap_local.policy.protocol import Answers

if TYPE_CHECKING:
    import numpy as np

    from nlap_local.backends.protocol import Backend, Completion, GenerationRequest
    from nlap_local.policy.execute import Outcome
    from nlap_local.policy.protocol import Round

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
    """Which episode to run: task, level (None: the task's first), seed, describer (a name or a label with
    options, "noisy:p_shape=0.2") and bench."""

    task: str
    level: str | None
    seed: int
    describer: str = "ground_truth"
    bench: str = "kit"


# An episode as a generator: its policy's steps (policy.protocol.PolicySteps), returning the EpisodeRun.
EpisodeSteps = Generator[tuple[Planner, tuple["GenerationRequest", ...]], Answers, EpisodeRun]


def episode_steps(cell: EpisodeCell, backend: Backend | None, config: PlannerConfig | None = None, *,
                  frames: bool = False, perfect: str = "oracle") -> EpisodeSteps:
    """Open and describe the episode, then run the condition's policy on it. `backend` None: the perfect-text
    baseline, the oracle's plan (`perfect` "oracle") or that plan at the described centres ("described")
    written as the policy's model would write it. Only ground truth, the baseline and the failure taxonomy
    are handed the bench's privileged side."""
    from nlap_local.env.view import TOP_VIEW
    from nlap_local.eval.audit import actuator
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.sweep import PERFECT
    from nlap_local.perception import describer_spec
    from nlap_local.policy.execute import StepRecord

    bench = get_bench(cell.bench)
    level = cell.level or bench.levels(cell.task)[0]
    config = config or PlannerConfig()
    describer = describer_spec(cell.describer).make()
    seconds: dict[str, float] = {}
    clock = time.perf_counter()
    with bench.open(cell.task, level, cell.seed) as episode:
        view, privileged = episode.view, episode.privileged
        shown = privileged if describer.needs_privileged else None

        def redescribe() -> Any:
            return describer.describe(view, view.seed, shown)

        description = redescribe()
        seconds["describe"] = time.perf_counter() - clock
        oracle_success = None
        policy = make_policy(config, backend)
        if backend is None:
            if privileged is None:
                raise ValueError(f"the perfect-text baseline needs the '{bench.name}' bench's oracle")
            from nlap_local.eval.perfect import perfect_plan

            plan, oracle_success = perfect_plan(privileged, description, view.facts.primitive, perfect)
            policy = make_policy(config, policy.perfect_backend(plan, description, view, PERFECT))
        shots = [view.observe((TOP_VIEW,))[TOP_VIEW].rgb] if frames else []

        def shoot(_: StepRecord) -> None:
            shots.append(view.observe((TOP_VIEW,))[TOP_VIEW].rgb)

        run = yield from policy.steps(view, description, actuator(episode, shoot if frames else None), redescribe)
    planner = policy.planner
    return EpisodeRun(cell.task, level, cell.seed, description.to_text(), run.result, run.outcome,
                      {**seconds, **run.seconds}, oracle_success, tuple(shots), planner.modes_record(),
                      planner.constraint_record(run.result.prompt), run.rounds)


def run_episode(task_id: str, level: str | None, seed: int, backend: Backend | None,
                config: PlannerConfig | None = None, *, describer: str = "ground_truth", bench: str = "kit",
                frames: bool = False, perfect: str = "oracle") -> EpisodeRun:
    """Run one episode. `backend` None plans with the perfect-text backend: the oracle's plan as JSON
    (`perfect` "oracle"), or that plan rewritten with the described centres (`perfect` "described")."""
    steps = episode_steps(EpisodeCell(task_id, level, seed, describer, bench), backend, config, frames=frames,
                          perfect=perfect)
    from nlap_local.backends.protocol import stream_completions

    asked: tuple[Planner, tuple[GenerationRequest, ...]] | EpisodeRun = next(steps)
    while not isinstance(asked, EpisodeRun):  # one round, or one per action in a closed loop
        planner, requests = asked
        assert planner.backend is not None  # a policy is only asked to plan with a backend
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
