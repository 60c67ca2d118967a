"""The NLaP planner: render the prompt for an episode description, call a backend, parse the plan."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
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
from nlap_local.policy import coords
from nlap_local.policy.parse import ParsedPlan, parse_plan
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

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend
    from nlap_local.perception.description import EpisodeDescription

PREFIX_MAX_CHARS = 1200


@dataclass(frozen=True)
class PlannerConfig:
    """How to prompt. `example` None follows the paper's table (NLAP.md 7); "same_task" or a task id
    overrides it. `reasoning_mode` None takes the condition's: "field" puts the reasoning as the first JSON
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

    def messages(self) -> tuple[Message, ...]:
        return (Message("system", self.system), Message("user", self.user))


@dataclass(frozen=True)
class PlanResult:
    """What the planner returns: the prompt, the raw text, the parsed plan, token counts and timings."""

    prompt: RenderedPrompt
    completion: Completion
    plan: ParsedPlan

    def to_dict(self) -> dict[str, Any]:
        c = self.completion
        return {"example_task": self.prompt.example_task, "template_hash": self.prompt.template_hash,
                "raw_text": c.text, "finish_reason": c.finish_reason, "prompt_tokens": c.prompt_tokens,
                "completion_tokens": c.completion_tokens, "prefill_seconds": round(c.prefill_seconds, 3),
                "decode_seconds": round(c.decode_seconds, 3), "backend": c.backend, "model": c.model,
                "error": self.plan.error, "reasoning": list(self.plan.reasoning),
                "actions": [a.to_dict() for a in self.plan.actions]}


class Planner:
    """Plans one episode per call: `plan(description, task, step_budget)`."""

    def __init__(self, backend: Backend, config: PlannerConfig | None = None) -> None:
        self.backend = backend
        self.config = config or PlannerConfig()
        self.condition: Condition = load_condition(self.config.condition)
        self.mode = reasoning_mode(self.config)

    def render(self, description: EpisodeDescription, task: str, step_budget: int) -> RenderedPrompt:
        """The system and user messages and the per-episode constraint."""
        limits = PlanLimits(description.scene_ids, step_budget)
        constraint = make_constraint(limits, self.mode)
        example_task, example = self._example(task)
        system = load_template(self.condition.system_template).render(system_values(self.mode))
        example_block = None if example is None else {
            "description": example.description,
            "output": example_output(example, self.mode, self.condition.example == "with_reasoning")}
        user = load_template(self.condition.user_template).render(
            {"example": example_block, "episode": description.to_text(), "step_budget": step_budget,
             "reasoning_mode": self.mode})
        shared = system + "\x00" + json.dumps(example_block, sort_keys=True)
        return RenderedPrompt(system, user, constraint, example_task, sha256_text(shared)[:16])

    def plan(self, description: EpisodeDescription, task: str, step_budget: int) -> PlanResult:
        """Render, generate under the constraint, and parse (a parse failure is a result, not an error)."""
        prompt = self.render(description, task, step_budget)
        request = self.request(prompt)
        clock = time.perf_counter()
        try:
            completion = self.backend.generate(request)
        except HttpBackendError as exc:
            if exc.fatal:
                raise
            return self.failed(prompt, exc, time.perf_counter() - clock)
        return self.finish(prompt, completion)

    def request(self, prompt: RenderedPrompt) -> GenerationRequest:
        """The backend request for a rendered prompt."""
        return GenerationRequest(prompt.messages(), prompt.constraint, self.config.sampling)

    def finish(self, prompt: RenderedPrompt, completion: Completion) -> PlanResult:
        """Parse a completion of `request(prompt)`."""
        return PlanResult(prompt, completion, parse_plan(completion.text, prompt.constraint.reasoning))

    def failed(self, prompt: RenderedPrompt, exc: HttpBackendError, seconds: float) -> PlanResult:
        """The result of a request the model's server failed: this episode fails, classified, and a sweep goes
        on (the backend already retried what it could)."""
        error = f"backend {exc.kind}: {exc}"
        completion = Completion("", "error", 0, 0, 0.0, seconds, backend=self.backend.name,
                                model=self.backend.model_id, validation_error=error,
                                validation_kind=f"backend_{exc.kind}")
        return PlanResult(prompt, completion, ParsedPlan((), (), error, backend_failed=True))

    def _example(self, task: str) -> tuple[str | None, Example | None]:
        if self.condition.example == "none":
            return None, None
        chosen = example_for(task, self.config.example)
        return chosen, load_example(chosen)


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


def system_values(mode: str) -> dict[str, Any]:
    """The system template's variables."""
    x0, y0, x1, y1 = coords.reachable_box()
    return {"space_width": SPACE_WIDTH, "space_height": SPACE_HEIGHT, "reasoning_mode": mode,
            "reach": {"x_min": x0, "y_min": y0, "x_max": x1, "y_max": y1}, "delimiter": DEFAULT_DELIMITER}


def example_output(example: Example, mode: str, with_reasoning: bool) -> str:
    """The example's answer exactly as a model would write it in `mode` (with or without reasoning)."""
    return format_output(example.actions, example.reasoning if with_reasoning else None, mode)


def format_output(actions: Any, reasoning: Any, mode: str) -> str:
    """A plan as text in `mode`, with the separators the grammar enforces (", " and ": ", one line)."""
    separators = (", ", ": ")
    if mode == "field":
        return json.dumps(plan_json(actions, reasoning), separators=separators, ensure_ascii=False)
    text = "".join(f"{i}. {step}\n" for i, step in enumerate(reasoning or (), start=1))
    return text + DEFAULT_DELIMITER + json.dumps(plan_json(actions), separators=separators, ensure_ascii=False)
