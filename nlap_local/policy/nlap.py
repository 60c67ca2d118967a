"""The NLaP planner: render the prompt for an episode description, call a backend, parse the plan."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from nlap_local.backends.constraint import (
    DEFAULT_DELIMITER,
    OutputConstraint,
    ReasoningPrefix,
    with_reasoning_field,
)
from nlap_local.backends.errors import HttpBackendError
from nlap_local.backends.protocol import Completion, GenerationRequest, Message, Sampling
from nlap_local.core.errors import ConfigError
from nlap_local.core.hashing import sha256_text
from nlap_local.perception.description import SPACE_HEIGHT, SPACE_WIDTH
from nlap_local.perception.space import reachable_box, round_point
from nlap_local.policy.parse import ParsedPlan, parse_plan
from nlap_local.policy.plan_rules import PlanRules
from nlap_local.policy.prompts import (
    REASONING_MODES,
    Condition,
    Example,
    example_for,
    load_condition,
    load_example,
    load_template,
)
from nlap_local.policy.schema import MAX_REASONING_STEPS, MAX_STEP_CHARS, PlanLimits, plan_json, plan_schema
from nlap_local.policy.vote import Vote, vote

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend
    from nlap_local.env.view import TaskFacts
    from nlap_local.perception.description import EpisodeDescription

PREFIX_MAX_CHARS = 1200


@dataclass(frozen=True)
class PlannerConfig:
    """How to prompt. `example` None follows the paper's table (NLAP.md 7, the task's `example_task`);
    "same_task" or a task id (canonical) overrides it. `reasoning_mode` None takes the condition's: "field" puts the reasoning as the first JSON
    field (one grammar, bounded steps: the default, because a small model then cannot ramble past its
    token budget before the plan), "prefix" lets it write free text, a delimiter, then the JSON."""

    condition: str = "cot"
    example: str | None = None
    reasoning_mode: str | None = None
    sampling: Sampling = field(default_factory=lambda: Sampling(max_tokens=1024))


@dataclass(frozen=True)
class RenderedPrompt:
    """The messages for one episode, the constraint and a hash of the shared prefix (for records)."""

    system: str
    user: str
    constraint: OutputConstraint
    example_task: str | None
    template_hash: str
    history: tuple[Message, ...] = ()  # closed loop: the answers and feedback since `user`, last a user message

    def messages(self) -> tuple[Message, ...]:
        return (Message("system", self.system), Message("user", self.user), *self.history)


@dataclass(frozen=True)
class PlanResult:
    """What the planner returns: the prompt, the raw text, the parsed plan, token counts and timings."""

    prompt: RenderedPrompt
    completion: Completion
    plan: ParsedPlan
    vote: Vote | None = None  # self-consistency: how the plan was chosen (the completion sums all samples)
    sample_texts: tuple[str, ...] = ()
    program: dict[str, Any] | None = None  # code as policies: how the sandbox's run of the program ended

    def to_dict(self) -> dict[str, Any]:
        c = self.completion
        extra = {"vote": self.vote.to_dict(), "sample_texts": list(self.sample_texts)} if self.vote else {}
        return {**extra, "example_task": self.prompt.example_task, "template_hash": self.prompt.template_hash,
                "raw_text": c.text, "finish_reason": c.finish_reason, "prompt_tokens": c.prompt_tokens,
                "completion_tokens": c.completion_tokens, "prefill_seconds": round(c.prefill_seconds, 3),
                "decode_seconds": round(c.decode_seconds, 3), "backend": c.backend, "model": c.model,
                "error": self.plan.error, "reasoning": list(self.plan.reasoning),
                "actions": [a.to_dict() for a in self.plan.actions],
                **({"matching": self.plan.matching} if self.plan.matching is not None else {}),
                **({"program": self.program} if self.program is not None else {}),
                **({"rules": c.validation_error} if c.validation_kind == "rules" else {})}


@dataclass(frozen=True)
class WrittenPlan:
    """A plan given in LLM space (the oracle's, for the perfect-text baseline), to be written as a model of a
    policy would write it: its actions, its reasoning, and our matching mode's table where it has one."""

    actions: tuple[dict[str, Any], ...]
    reasoning: tuple[str, ...]
    table: dict[str, Any] | None = None


class Planner:
    """Plans one episode per call: `plan(description, facts)`."""

    def __init__(self, backend: Backend | None, config: PlannerConfig | None = None) -> None:
        self.backend = backend
        self.config = config or PlannerConfig()
        self.condition: Condition = load_condition(self.config.condition)
        self.mode = reasoning_mode(self.config)

    def rules(self, description: EpisodeDescription, facts: TaskFacts, step_budget: int, min_actions: int = 1,
              history: Sequence[Any] = ()) -> PlanRules | None:
        """Our modes' rules for this episode (None: the paper's free coordinates); `history`: a closed loop's
        earlier rounds (policy.closed_loop.Round)."""
        return episode_rules(self.condition, self.mode, description, facts, step_budget, min_actions, history)

    def constraint(self, description: EpisodeDescription, facts: TaskFacts, step_budget: int,
                   min_actions: int = 1, history: Sequence[Any] = ()) -> OutputConstraint:
        """The per-episode constraint: our modes' rules, else the paper's strict schema."""
        return self._constraint(self.rules(description, facts, step_budget, min_actions, history), description,
                                step_budget, min_actions)

    def _constraint(self, rules: PlanRules | None, description: EpisodeDescription, step_budget: int,
                    min_actions: int = 1) -> OutputConstraint:
        return rules.constraint() if rules else make_constraint(
            PlanLimits(description.scene_ids, step_budget, min_actions), self.mode)

    def render(self, description: EpisodeDescription, facts: TaskFacts) -> RenderedPrompt:
        """The system and user messages and the per-episode constraint."""
        step_budget = facts.step_budget
        rules = self.rules(description, facts, step_budget)
        constraint = self._constraint(rules, description, step_budget)
        example_task, example = self._example(facts)
        system = load_template(self.condition.system_template).render(
            system_values(self.mode, self.condition, rules))
        example_block = None if example is None else {
            "description": example.description,
            "output": example_output(example, self.mode, self.condition.example == "with_reasoning", self.condition)}
        user = load_template(self.condition.user_template).render(
            {"example": example_block, "episode": description.to_text(), "step_budget": step_budget,
             "reasoning_mode": self.mode, "matching": self.condition.matching})
        if self.condition.loop == "closed":
            user += " " + load_template("closed_first").render({})
        shared = system + "\x00" + json.dumps(example_block, sort_keys=True)
        return RenderedPrompt(system, user, constraint, example_task, sha256_text(shared)[:16])

    def followup(self, prompt: RenderedPrompt, answer: str, feedback: str, description: EpisodeDescription,
                 facts: TaskFacts, steps_left: int, rounds: Sequence[Any]) -> RenderedPrompt:
        """The closed loop's next round: the conversation so far, the model's last answer, then `feedback`;
        the constraint of the table as `description` now shows it, for at most `steps_left` actions, where an
        empty plan says the task is done (our modes also allow what the earlier `rounds` showed)."""
        history = (*prompt.history, Message("assistant", answer), Message("user", feedback))
        constraint = self.constraint(description, facts, steps_left, min_actions=0, history=rounds)
        return replace(prompt, constraint=constraint, history=history)

    def plan(self, description: EpisodeDescription, facts: TaskFacts) -> PlanResult:
        """Render, generate under the constraint, and parse (a parse failure is a result, not an error)."""
        from nlap_local.backends.protocol import stream_completions

        if self.backend is None:
            raise ValueError("this planner was made without a backend: it can render prompts, not plan")
        prompt = self.render(description, facts)
        clock = time.perf_counter()
        answers: dict[int, Completion | BaseException] = dict(stream_completions(self.backend, self.requests(prompt)))
        return self.finish_all(prompt, [answers[i] for i in sorted(answers)], time.perf_counter() - clock)

    def request(self, prompt: RenderedPrompt) -> GenerationRequest:
        """The backend request for a rendered prompt."""
        return GenerationRequest(prompt.messages(), prompt.constraint, self.config.sampling)

    def requests(self, prompt: RenderedPrompt) -> tuple[GenerationRequest, ...]:
        """The request, or with self-consistency the condition's N sampled ones (seeds seed .. seed + N - 1,
        the same prompt, so their prefix is evaluated once)."""
        if self.condition.samples == 1:
            return (self.request(prompt),)
        base = self.config.sampling
        return tuple(GenerationRequest(prompt.messages(), prompt.constraint,
                                       replace(base, temperature=self.condition.sample_temperature, seed=base.seed + k))
                     for k in range(self.condition.samples))

    def finish_all(self, prompt: RenderedPrompt, answers: Sequence[Completion | BaseException],
                   seconds: float) -> PlanResult:
        """The result of `requests(prompt)`: one answer as `finish`; several voted on, their costs summed.
        A non-fatal server error counts as an invalid sample; any other exception is raised."""
        results = []
        for answer in answers:
            if isinstance(answer, HttpBackendError) and not answer.fatal:
                results.append(self.failed(prompt, answer, seconds))
            elif isinstance(answer, BaseException):
                raise answer
            else:
                results.append(self.finish(prompt, answer))
        if len(results) == 1:
            return results[0]
        chosen = vote([r.plan for r in results])
        won = results[chosen.winner]
        cs = [r.completion for r in results]
        total = replace(won.completion, completion_tokens=sum(c.completion_tokens for c in cs),
                        forced_tokens=sum(c.forced_tokens for c in cs),
                        prompt_tokens_evaluated=sum(c.prompt_tokens_evaluated for c in cs),
                        prefill_seconds=sum(c.prefill_seconds for c in cs),
                        decode_seconds=sum(c.decode_seconds for c in cs))
        return PlanResult(prompt, total, won.plan, chosen, tuple(c.text for c in cs), won.program)

    def finish(self, prompt: RenderedPrompt, completion: Completion) -> PlanResult:
        """Parse a completion of `request(prompt)` (in a closed loop's later rounds an empty plan is valid
        JSON: it says the task is done)."""
        return PlanResult(prompt, completion, parse_plan(completion.text, prompt.constraint.reasoning,
                                                         allow_empty=bool(prompt.history)))

    def write(self, plan: WrittenPlan, rules: PlanRules | None) -> str:
        """`plan` as this planner's model would write it: in its reasoning mode and, with our modes' `rules`
        (its episode's, from `rules()`), in their structure, the plan anchored to the positions they allow."""
        if rules is None:
            return format_output(plan.actions, plan.reasoning, self.mode)
        from nlap_local.policy.plan_rules import anchored_plan

        table = plan.table if rules.matching != "none" else None
        return format_output(anchored_plan(plan.actions, rules, table) if plan.actions else (), plan.reasoning,
                             self.mode, table=table, matching=rules.matching, point_first=rules.anchor == "point")

    def constraint_record(self, prompt: RenderedPrompt) -> dict[str, Any]:
        """How the episode's constraint was enforced: by whom, and whether our modes' rules were applied while
        decoding (llguidance, staged) or only checked afterwards (a server gets the first stage's schema)."""
        enforced = self.backend.capabilities.constraint if self.backend is not None else "none"
        staged = prompt.constraint.staging is not None
        return {"enforced_by": enforced, "rules": ("staged" if enforced == "llguidance" else "checked after")
                if staged else "none"}

    def modes_record(self) -> dict[str, Any]:
        """Our modes as the condition sets them (records and transcripts; all "none"/1: the paper's protocol)."""
        c = self.condition
        return {"anchor": c.anchor, "matching": c.matching, "samples": c.samples,
                **({"sample_temperature": c.sample_temperature} if c.samples > 1 else {}),
                **({"loop": c.loop} if c.loop != "open" else {})}

    def failed(self, prompt: RenderedPrompt, exc: HttpBackendError, seconds: float) -> PlanResult:
        """The result of a request the model's server failed: this episode fails, classified, and a sweep goes
        on (the backend already retried what it could)."""
        error = f"backend {exc.kind}: {exc}"
        backend, model = (self.backend.name, self.backend.model_id) if self.backend is not None else ("", "")
        completion = Completion("", "error", 0, 0, 0.0, seconds, backend=backend, model=model,
                                validation_error=error, validation_kind=f"backend_{exc.kind}")
        return PlanResult(prompt, completion, ParsedPlan((), (), error, backend_failed=True))

    def _example(self, facts: TaskFacts) -> tuple[str | None, Example | None]:
        if self.condition.example == "none":
            return None, None
        chosen = example_for(facts, self.config.example)
        return chosen, load_example(chosen)


def episode_rules(condition: Condition, mode: str, description: EpisodeDescription, facts: TaskFacts,
                  step_budget: int, min_actions: int = 1, history: Sequence[Any] = ()) -> PlanRules | None:
    """The rules of our modes for one episode under `condition` (None: the paper's free coordinates). In a
    closed loop's later round, `history` (its earlier rounds) adds the positions they showed as destinations
    and where their actions put objects as starts."""
    if condition.anchor == "none" and condition.matching == "none":
        return None
    seen: set[tuple[int, int]] = set()
    put: dict[int, tuple[int, int]] = {}
    for past in history:
        seen |= {(o.position.x, o.position.y) for o in past.description.environment.objects if o.position is not None}
        step = past.step
        if step is not None and step.planned.action_type == "pick_and_place":
            put[step.planned.target_object_id] = round_point(step.planned.end.x, step.planned.end.y)
    return PlanRules.for_episode(description, facts, step_budget, anchor=condition.anchor,
                                 matching=condition.matching, reasoning=mode, prefix_chars=PREFIX_MAX_CHARS,
                                 min_actions=min_actions, seen=tuple(sorted(seen)),
                                 put=tuple((i, x, y) for i, (x, y) in sorted(put.items())))


def reasoning_mode(config: PlannerConfig) -> str:
    """The reasoning mode a config asks for: its own, else its condition's default."""
    mode = config.reasoning_mode or load_condition(config.condition).reasoning_mode
    if mode not in REASONING_MODES:
        raise ConfigError(f"Unknown reasoning mode '{mode}'.", hint=f"Use one of {', '.join(REASONING_MODES)}.")
    return mode


def make_constraint(limits: PlanLimits, mode: str) -> OutputConstraint:
    """The strict plan schema, with the reasoning as first field (mode "field") or as a free prefix."""
    schema = plan_schema(limits)
    if mode == "field":
        schema = with_reasoning_field(schema, max_steps=MAX_REASONING_STEPS, max_step_chars=MAX_STEP_CHARS)
        return OutputConstraint.from_schema(schema, name="action_plan")
    return OutputConstraint.from_schema(schema, reasoning=ReasoningPrefix(DEFAULT_DELIMITER, PREFIX_MAX_CHARS),
                                        name="action_plan")


def system_values(mode: str, condition: Condition | None = None, rules: PlanRules | None = None) -> dict[str, Any]:
    """The system template's variables (our modes' paragraphs follow `rules`; None: the paper's prompt)."""
    x0, y0, x1, y1 = reachable_box()
    point_first = rules is not None and rules.anchor == "point"
    fields = '"action_type", "from" {"x", "y"}, "target_object_id", "rotation" and "to" {"x", "y"}' if point_first \
        else '"action_type", "target_object_id", "rotation", "from" {"x", "y"} and "to" {"x", "y"}'
    return {"space_width": SPACE_WIDTH, "space_height": SPACE_HEIGHT, "reasoning_mode": mode,
            "reach": {"x_min": x0, "y_min": y0, "x_max": x1, "y_max": y1}, "delimiter": DEFAULT_DELIMITER,
            "anchor": rules.anchor if rules else "none", "matching": rules.matching if rules else "none",
            "primitive": rules.primitive if rules else "pick_and_place",
            "moves_unnamed": bool(rules and rules.moves_unnamed), "action_fields": fields}


def example_output(example: Example, mode: str, with_reasoning: bool, condition: Condition | None = None) -> str:
    """The example's answer exactly as a model would write it in `mode` (with or without reasoning), in the
    condition's structure (with the example's matching table, "from" first when anchored point first)."""
    matching = condition.matching if condition else "none"
    return format_output(example.actions, example.reasoning if with_reasoning else None, mode,
                         table=example.matching if matching != "none" else None, matching=matching,
                         point_first=bool(condition and condition.anchor == "point"))


def format_output(actions: Any, reasoning: Any, mode: str, *, table: dict[str, Any] | None = None,
                  matching: str = "none", point_first: bool = False) -> str:
    """A plan as text in `mode`, with the separators the grammar enforces (", " and ": ", one line)."""
    separators = (", ", ": ")
    if mode == "field":
        body = plan_json(actions, reasoning, table=table, matching=matching, point_first=point_first)
        return json.dumps(body, separators=separators, ensure_ascii=False)
    text = "".join(f"{i}. {step}\n" for i, step in enumerate(reasoning or (), start=1))
    body = plan_json(actions, table=table, matching=matching, point_first=point_first)
    return text + DEFAULT_DELIMITER + json.dumps(body, separators=separators, ensure_ascii=False)
