"""The closed loop (ours): after each action the scene is described again, the model told what happened, and it
plans the rest; only the first action of each plan runs."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from nlap_local.backends.errors import ContextWindowFull
from nlap_local.policy.execute import (
    BACKEND_ERROR,
    NO_VALID_PLAN,
    Outcome,
    StepRecord,
    judge,
)
from nlap_local.policy.nlap import Planner, WrittenPlan
from nlap_local.policy.parse import ParsedPlan
from nlap_local.policy.prompts import load_template
from nlap_local.policy.protocol import PolicyRun, PolicySteps, Round

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend, Completion, GenerationRequest
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.description import EpisodeDescription, ObjectDescription
    from nlap_local.policy.execute import Actuator
    from nlap_local.policy.nlap import PlanResult, RenderedPrompt


# The context window a closed loop's local backend is loaded with (never past the model's own): each round adds
# an answer and a table, some 500-1500 tokens, to a 1.5-2.5k-token first prompt.
CONTEXT = 16384
# A described object counts as moved by an action when its centre shifted this far (LLM units: two front-image
# pixels) or its rotation changed; another than the action's target not if its visible box shrank by more than
# OCCLUDED with its centre inside its old box: then what the action put down in front of it hides part of it.
MOVED_UNITS = 16
OCCLUDED = 0.1


def stable_ids(first: EpisodeDescription, now: EpisodeDescription) -> EpisodeDescription:
    """`now` with every scene object under the id it had in `first` (the same body), so that ids never change
    between rounds (a describer numbers in listing order, and an object that becomes hidden or visible would
    shift the rest); an object `first` did not show gets a new id above all of `first`'s."""
    by_segm = {body: object_id for object_id, body in first.id_to_segm.items()}
    fresh = max((o.id for o in first.objects), default=0)
    objects, id_to_segm, id_to_key = [], {}, dict(first.id_to_key)
    for obj in now.environment.objects:
        body = now.id_to_segm.get(obj.id)
        new_id = by_segm.get(body) if body is not None else None
        if new_id is None:
            fresh += 1
            new_id = fresh
        objects.append(replace(obj, id=new_id))
        if body is not None:
            id_to_segm[new_id] = body
        if obj.id in now.id_to_key:
            id_to_key[new_id] = now.id_to_key[obj.id]
    environment = replace(now.environment, objects=tuple(objects))
    return replace(first, environment=environment, id_to_segm=id_to_segm, id_to_key=id_to_key)


def moved_ids(before: EpisodeDescription, after: EpisodeDescription, target: int) -> list[int]:
    """The scene ids (stable across rounds) whose description says an action on `target` moved them: their
    centre moved or they turned, or they appeared or vanished."""
    old = {o.id: o for o in before.environment.objects}
    new = {o.id: o for o in after.environment.objects}
    return sorted(i for i in old.keys() | new.keys() if _moved(old.get(i), new.get(i), i == target))


def _moved(a: ObjectDescription | None, b: ObjectDescription | None, target: bool) -> bool:
    if a is None or b is None:
        return True
    if a.rotation != b.rotation:
        return True
    if a.position is None or b.position is None:
        return False
    shifted = math.dist((a.position.x, a.position.y), (b.position.x, b.position.y)) > MOVED_UNITS
    return shifted and (target or not _occluded(a, b))


def _occluded(a: ObjectDescription, b: ObjectDescription) -> bool:
    """Whether b looks like a partly hidden a: its visible box smaller by more than OCCLUDED in width or height,
    and its centre still inside a's box (a hidden part moves the centroid within the object, a move takes it
    out; an object moved far away also looks smaller, through the front camera's perspective)."""
    if a.size is None or b.size is None or a.position is None or b.position is None:
        return False
    shrank = b.size.width < (1 - OCCLUDED) * a.size.width or b.size.height < (1 - OCCLUDED) * a.size.height
    inside = (abs(b.position.x - a.position.x) <= a.size.width / 2
              and abs(b.position.y - a.position.y) <= a.size.height / 2)
    return shrank and inside


def feedback(step: StepRecord, before: EpisodeDescription, after: EpisodeDescription, steps_left: int) -> str:
    """What the model is told after an action, from what it can see: what it did, which objects the new
    description shows moved and where they are now, and the table (a pick the benchmark says did nothing,
    as its verdict's `executed`, is "nothing_picked")."""
    planned = step.planned
    moved_now = moved_ids(before, after, planned.target_object_id)
    if not moved_now:
        picking = planned.action_type == "pick_and_place" and not step.result.executed
        happened = "nothing_picked" if picking else "nothing_moved"
    else:
        happened = "as_meant" if planned.target_object_id in moved_now else "wrong_object"
    where = {o.id: o for o in after.environment.objects}
    was = {o.id: o for o in before.environment.objects}
    moved = []
    for object_id in moved_now:
        seen = where.get(object_id)
        shown = seen or was[object_id]
        moved.append({"id": object_id, "shape": shown.shape, "texture": shown.texture,
                      "position": None if seen is None else seen.position})
    environment = "\n".join(o.to_text() for o in after.environment.objects) or "(no objects visible)"
    return load_template("closed_feedback").render(
        {"step": step.index + 1, "action": planned, "happened": happened, "moved": moved,
         "environment": environment, "steps_left": steps_left})


def closed_loop_outcome(view: EpisodeView, steps: list[StepRecord], rounds: list[Round]) -> Outcome:
    """Success, else the first issue a step met, else an answer that was no plan, else the budget or the task's
    check (judged on the actions that ran)."""
    last = rounds[-1].result.plan if rounds else None
    if not steps and last is not None and not last.valid and not last.done:
        return Outcome(False, BACKEND_ERROR if last.backend_failed else last.failure or NO_VALID_PLAN,
                       last.error or "the plan has no actions")
    ran = ParsedPlan((), tuple(s.planned for s in steps))
    outcome = judge(view, ran, steps)
    if outcome.success or any(s.issues for s in steps) or last is None or last.valid or last.done:
        return outcome
    reason = last.failure or NO_VALID_PLAN
    return Outcome(False, reason, f"round {len(rounds)}: {last.error}; the episode then: {view.result.reason}",
                   tuple(steps))


class ClosedLoop:
    """Our closed loop as a policy: a round per action until the task is done, the model says it is, the budget
    runs out, or the conversation outgrows the context window."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner

    def steps(self, view: EpisodeView, description: EpisodeDescription, actuator: Actuator,
              redescribe: Callable[[], EpisodeDescription]) -> PolicySteps:
        """The rounds of one episode: it yields (planner, requests) per round and takes their answers. Stops at
        success, the task's failure, the step budget, an answer that is no plan, an empty plan (the model says
        it is done), or a conversation that no longer fits the context window (the outcome's detail says so)."""
        planner, facts = self.planner, view.facts
        clock = time.perf_counter()
        prompt: RenderedPrompt = planner.render(description, facts)
        first, current = description, description
        message = prompt.user
        rounds: list[Round] = []
        steps: list[StepRecord] = []
        stopped = None
        while True:
            asked = time.perf_counter()
            answers = yield planner, planner.requests(prompt)
            full = next((a for a in answers if isinstance(a, ContextWindowFull)), None)
            if full is not None and rounds:  # the conversation outgrew the context: the loop ends here
                stopped = f"round {len(rounds) + 1} was not asked: {full}"
                break
            result = planner.finish_all(prompt, answers, time.perf_counter() - asked)
            plan = result.plan
            step = None
            if plan.valid:
                step = actuator.act(len(steps), plan.actions[0], current.id_to_segm)
                steps.append(step)
            rounds.append(Round(message, result, step, current))
            left = view.steps_left
            if step is None or view.result.done or left <= 0:
                break
            after = stable_ids(first, redescribe())
            message = feedback(step, current, after, left)
            prompt = planner.followup(prompt, result.completion.text, message, after, facts, left, rounds)
            current = after
        outcome = closed_loop_outcome(view, steps, rounds)
        if stopped:
            outcome = replace(outcome, detail=f"{outcome.detail} ({stopped})")
        total = summed(rounds)
        # "plan": the model's time over all rounds; "execute": the rest (actions, describing, rendering)
        model = total.completion.prefill_seconds + total.completion.decode_seconds
        seconds = {"plan": model, "execute": max(0.0, time.perf_counter() - clock - model)}
        return PolicyRun(total, outcome, tuple(rounds), seconds)

    def perfect_backend(self, plan: WrittenPlan, description: EpisodeDescription, view: EpisodeView,
                        model_id: str) -> Backend:
        """In round r (r answers already in the conversation) the plan's actions from the r-th on, an empty plan
        once they are all done; with our modes in each round's rules (the request's staging: where objects are
        now) and the plan's table."""
        from nlap_local.backends.scripted import ScriptedBackend
        from nlap_local.policy.plan_rules import PlanRules

        def reply(request: GenerationRequest) -> str:
            done = sum(m.role == "assistant" for m in request.messages)
            rest = replace(plan, actions=plan.actions[done:])
            rules = request.constraint.staging if request.constraint is not None else None
            return self.planner.write(rest, rules if isinstance(rules, PlanRules) else None)

        return ScriptedBackend(reply, model_id=model_id)


def summed(rounds: list[Round]) -> PlanResult:
    """One PlanResult for the whole episode: the first round's prompt and reasoning, the actions that ran, the
    last answer's text, and every round's tokens and seconds added up."""
    from nlap_local.policy.nlap import PlanResult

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
