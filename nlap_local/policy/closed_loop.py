"""The closed loop (ours): after each action the scene is described again, the model told what happened, and it
plans the rest; only the first action of each plan runs."""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from nlap_local.backends.errors import ContextWindowFull
from nlap_local.policy.execute import (
    BACKEND_ERROR,
    NO_VALID_PLAN,
    NOTHING_PICKED,
    WRONG_OBJECT,
    Outcome,
    StepRecord,
    judge,
    run_step,
)
from nlap_local.policy.parse import ParsedPlan
from nlap_local.policy.prompts import load_template

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Completion, GenerationRequest
    from nlap_local.perception.description import EpisodeDescription
    from nlap_local.policy.planner import Planner, PlanResult, RenderedPrompt
    from nlap_local.tasks.episode import Episode


# The context window a closed loop's local backend is loaded with (never past the model's own): each round adds
# an answer and a table, some 500-1500 tokens, to a 1.5-2.5k-token first prompt.
CONTEXT = 16384


@dataclass(frozen=True)
class Round:
    """One round: the message that opened it (the first prompt, or the feedback), the answer, and the action it
    ran (None: the answer was no plan, or said the task is done)."""

    message: str
    result: PlanResult
    step: StepRecord | None
    description: EpisodeDescription  # the table this round's answer was written from

    def to_dict(self) -> dict[str, Any]:
        return {"message": self.message, "plan": self.result.to_dict(),
                "step": None if self.step is None else self.step.to_dict(),
                "done": self.result.plan.done}


def stable_ids(first: EpisodeDescription, now: EpisodeDescription) -> EpisodeDescription:
    """`now` with every scene object under the id it had in `first` (the same body), so that ids never change
    between rounds (a describer numbers in listing order, and an object that becomes hidden or visible would
    shift the rest); an object `first` did not show gets a new id above all of `first`'s."""
    by_body = {body: object_id for object_id, body in first.id_to_body.items()}
    fresh = max((o.id for o in first.objects), default=0)
    objects, id_to_body, id_to_key = [], {}, dict(first.id_to_key)
    for obj in now.environment.objects:
        body = now.id_to_body.get(obj.id)
        new_id = by_body.get(body) if body is not None else None
        if new_id is None:
            fresh += 1
            new_id = fresh
        objects.append(replace(obj, id=new_id))
        if body is not None:
            id_to_body[new_id] = body
        if obj.id in now.id_to_key:
            id_to_key[new_id] = now.id_to_key[obj.id]
    environment = replace(now.environment, objects=tuple(objects))
    return replace(first, environment=environment, id_to_body=id_to_body, id_to_key=id_to_key)


def feedback(step: StepRecord, before: EpisodeDescription, after: EpisodeDescription, steps_left: int) -> str:
    """What the model is told after an action: what it did, what moved and where it is now, and the table."""
    planned = step.planned
    if not step.moved:
        picking = planned.action_type == "pick_and_place" and NOTHING_PICKED in step.issues
        happened = "nothing_picked" if picking else "nothing_moved"
    else:
        happened = "wrong_object" if WRONG_OBJECT in step.issues else "as_meant"
    key_to_id = {key: object_id for object_id, key in after.id_to_key.items() if object_id in after.id_to_body}
    where = {o.id: o for o in after.environment.objects}
    moved = []
    for key in step.moved:
        object_id = key_to_id.get(key)
        seen = where.get(object_id) if object_id is not None else None
        old = next((o for o in before.environment.objects if before.id_to_key.get(o.id) == key), None)
        shown = seen or old
        if object_id is None or shown is None:
            continue
        moved.append({"id": object_id, "shape": shown.shape, "texture": shown.texture,
                      "position": None if seen is None else seen.position})
    environment = "\n".join(o.to_text() for o in after.environment.objects) or "(no objects visible)"
    return load_template("closed_feedback").render(
        {"step": step.index + 1, "action": planned, "happened": happened, "moved": moved,
         "environment": environment, "steps_left": steps_left})


def closed_loop_outcome(episode: Episode, steps: list[StepRecord], rounds: list[Round]) -> Outcome:
    """Success, else the first issue a step met, else an answer that was no plan, else the budget or the task's
    check (judged on the actions that ran)."""
    last = rounds[-1].result.plan if rounds else None
    if not steps and last is not None and not last.valid and not last.done:
        return Outcome(False, BACKEND_ERROR if last.backend_failed else last.failure or NO_VALID_PLAN,
                       last.error or "the plan has no actions")
    ran = ParsedPlan((), tuple(s.planned for s in steps))
    outcome = judge(episode, ran, steps)
    if outcome.success or any(s.issues for s in steps) or last is None or last.valid or last.done:
        return outcome
    reason = last.failure or NO_VALID_PLAN
    return Outcome(False, reason, f"round {len(rounds)}: {last.error}; the episode then: {episode.result.reason}",
                   tuple(steps))


Answers = Sequence["Completion | BaseException"]  # a round's completions (or the backend's errors), in order
Rounds = Generator[tuple["Planner", tuple["GenerationRequest", ...]], Answers,
                   tuple["PlanResult", Outcome, tuple[Round, ...]]]


def closed_loop_steps(planner: Planner, episode: Episode, description: EpisodeDescription, task: str,
                      describer: str, on_step: Callable[[StepRecord], None] | None = None) -> Rounds:
    """The rounds of one episode as a generator: it yields (planner, requests) per round and takes their
    answers; it returns (the summed PlanResult, the outcome, the rounds). Stops at success, the task's failure,
    the step budget, an answer that is no plan, an empty plan (the model says it is done), or a conversation
    that no longer fits the context window (the outcome's detail says so)."""
    from nlap_local.perception import describe

    budget = episode.spec.step_budget
    prompt: RenderedPrompt = planner.render(description, task, budget)
    first, current = description, description
    message = prompt.user
    rounds: list[Round] = []
    steps: list[StepRecord] = []
    stopped = None
    while True:
        clock = time.perf_counter()
        answers = yield planner, planner.requests(prompt)
        full = next((a for a in answers if isinstance(a, ContextWindowFull)), None)
        if full is not None and rounds:  # the conversation outgrew the context: the loop ends here
            stopped = f"round {len(rounds) + 1} was not asked: {full}"
            break
        result = planner.finish_all(prompt, answers, time.perf_counter() - clock)
        plan = result.plan
        step = None
        if plan.valid:
            step = run_step(episode, len(steps), plan.actions[0], current.id_to_body)
            steps.append(step)
            if on_step is not None:
                on_step(step)
        rounds.append(Round(message, result, step, current))
        left = budget - episode.state.step
        if step is None or episode.result.done or left <= 0:
            break
        after = stable_ids(first, describe(episode, describer))
        message = feedback(step, current, after, left)
        prompt = planner.followup(prompt, result.completion.text, message, after, task, left, rounds)
        current = after
    outcome = closed_loop_outcome(episode, steps, rounds)
    if stopped:
        outcome = replace(outcome, detail=f"{outcome.detail} ({stopped})")
    return summed(rounds), outcome, tuple(rounds)


def summed(rounds: list[Round]) -> PlanResult:
    """One PlanResult for the whole episode: the first round's prompt and reasoning, the actions that ran, the
    last answer's text, and every round's tokens and seconds added up."""
    from nlap_local.policy.planner import PlanResult

    results = [r.result for r in rounds]
    cs: list[Completion] = [r.completion for r in results]
    total = replace(cs[-1], prompt_tokens=sum(c.prompt_tokens for c in cs),
                    prompt_tokens_evaluated=sum(c.prompt_tokens_evaluated for c in cs),
                    prompt_tokens_reused=sum(c.prompt_tokens_reused for c in cs),
                    completion_tokens=sum(c.completion_tokens for c in cs),
                    forced_tokens=sum(c.forced_tokens for c in cs),
                    prefill_seconds=sum(c.prefill_seconds for c in cs),
                    decode_seconds=sum(c.decode_seconds for c in cs))
    last = results[-1].plan
    ran = tuple(r.step.planned for r in rounds if r.step is not None)
    error = None if ran or last.valid or last.done else last.error
    plan = ParsedPlan(results[0].plan.reasoning, ran, error, last.backend_failed and not ran,
                      results[0].plan.matching, None if ran else last.failure)
    return PlanResult(results[0].prompt, total, plan)
