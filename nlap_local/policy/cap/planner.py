"""The code-as-policies planner (ours): prompt for a program, decode it under the grammar, run it in the sandbox."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any

from nlap_local.backends.constraint import OutputConstraint
from nlap_local.core.errors import ConfigError
from nlap_local.core.hashing import sha256_text
from nlap_local.perception.space import reachable_box
from nlap_local.policy.cap.api import ACTIONS, API_DOC, HELPERS, VALUES, actions_from_calls, episode_api
from nlap_local.policy.cap.sandbox import DEFAULT_LIMITS, REJECTED, Api, Limits, ProgramOutcome, run_program
from nlap_local.policy.execute import PROGRAM_ERROR, PROGRAM_REJECTED
from nlap_local.policy.nlap import Planner, PlannerConfig, PlanResult, RenderedPrompt, WrittenPlan
from nlap_local.policy.parse import ParsedPlan, action_from_dict
from nlap_local.policy.prompts import example_for, load_condition, load_example, load_template, prompts_dir
from nlap_local.policy.schema import MAX_REASONING_STEPS

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend, Completion
    from nlap_local.env.view import TaskFacts
    from nlap_local.perception.description import EpisodeDescription
    from nlap_local.policy.plan_rules import PlanRules

POLICY = "cap"
MAX_LINES = 40  # of a program, its comment lines included (the grammar's bound; the examples use at most 28)
MAX_COMMENT_LINES = MAX_REASONING_STEPS  # the reasoning's lines, bounded as NLaP's reasoning steps are
FENCES = ("```python\n", "```py\n", "```\n")  # what a server's unconstrained reply may wrap a program in
# The context window a CaP sweep's local backend is loaded with (never past the model's own): the API's
# reference and the example program make prompts of up to about 3.3k tokens, plus max_tokens.
CONTEXT = 8192


@dataclass(frozen=True)
class CapExample:
    """The one-shot example of a task: the NLaP example's episode, with its program and its reasoning lines."""

    task: str
    description: str
    program: str
    reasoning: tuple[str, ...]

    def output(self, with_reasoning: bool) -> str:
        """The example's answer as a model writes it: the reasoning as `# ` lines (if shown), then the code."""
        return program_text(self.program, self.reasoning if with_reasoning else ())


def program_text(program: str, reasoning: tuple[str, ...] | list[str] = ()) -> str:
    """A program with its reasoning as a leading block of `# ` comment lines."""
    return "".join(f"# {line}\n" for line in reasoning) + program


def load_cap_example(task: str) -> CapExample:
    """prompts/cap/examples/<task>/ (program.py, reasoning.txt) on the episode of the task's NLaP example."""
    folder = prompts_dir() / "cap" / "examples" / task
    program_path, reasoning_path = folder / "program.py", folder / "reasoning.txt"
    if not program_path.is_file() or not reasoning_path.is_file():
        raise ConfigError(f"There is no code-as-policies example for task '{task}' (no {program_path} and "
                          f"{reasoning_path}).", hint="Write both, or pick another task's example with --example.")
    lines = tuple(line.strip() for line in reasoning_path.read_text(encoding="utf-8").splitlines() if line.strip())
    return CapExample(task, load_example(task).description, program_path.read_text(encoding="utf-8"), lines)


@lru_cache(maxsize=1)
def program_constraint() -> OutputConstraint:
    """The grammar of the programs the sandbox accepts against the episode API: at least one and at most
    MAX_COMMENT_LINES comment lines first (the reasoning comes first, as NLaP's required reasoning field does),
    and a blank line ends the code (as the closing brace ends an NLaP plan; without it a small model copies
    the prompt's next block after its program). The same for every episode, so a backend compiles it once."""
    from nlap_local.policy.cap.grammar import program_grammar

    grammar = program_grammar(VALUES, ACTIONS + HELPERS, max_lines=MAX_LINES, comments="required",
                              max_comments=MAX_COMMENT_LINES, end_at_blank_line=True)
    return OutputConstraint.from_lark(grammar, name="program")


@dataclass(frozen=True)
class ProgramPrompt(RenderedPrompt):
    """A rendered CaP prompt, with what the program will run against: the episode's API and the limits."""

    api: Api = field(kw_only=True)
    limits: Limits = field(kw_only=True)
    description: EpisodeDescription = field(kw_only=True)


class CapPlanner(Planner):
    """Plans one episode as a program: the same interface as the NLaP Planner (render, requests, finish_all)."""

    def __init__(self, backend: Backend | None, config: PlannerConfig | None = None) -> None:
        self.backend = backend
        self.config = config or PlannerConfig(condition="cap-cot")
        self.condition = load_condition(self.config.condition)
        if self.condition.policy != POLICY:
            raise ConfigError(f"Condition '{self.condition.name}' is not a code-as-policies condition.",
                              hint="The CaP conditions are cap-cot and cap-no_cot.")
        if self.config.reasoning_mode is not None:
            raise ConfigError(f"Condition '{self.condition.name}' writes a program: a reasoning mode "
                              f"('{self.config.reasoning_mode}') applies to NLaP conditions only.",
                              hint="Drop --reasoning-mode; the program's reasoning is its leading comments.")
        self.mode = POLICY

    def rules(self, description: EpisodeDescription, facts: TaskFacts, step_budget: int, min_actions: int = 1,
              history: Sequence[Any] = ()) -> None:
        """No plan rules: the grammar and the sandbox decide what a program may do."""
        return None

    def render(self, description: EpisodeDescription, facts: TaskFacts) -> ProgramPrompt:
        """The system message (with the API's reference), the user message and the program grammar."""
        step_budget = facts.step_budget
        x0, y0, x1, y1 = reachable_box()
        system = load_template(self.condition.system_template).render(
            {"api_doc": API_DOC, "reach": {"x_min": x0, "y_min": y0, "x_max": x1, "y_max": y1}})
        example_task, example_block = None, None
        if self.condition.example != "none":
            example_task = example_for(facts, self.config.example)
            example = load_cap_example(example_task)
            example_block = {"description": example.description,
                             "output": example.output(self.condition.example == "with_reasoning")}
        user = load_template(self.condition.user_template).render(
            {"example": example_block, "episode": description.to_text(), "step_budget": step_budget})
        shared = system + "\x00" + json.dumps(example_block, sort_keys=True)
        return ProgramPrompt(system, user, program_constraint(), example_task, sha256_text(shared)[:16],
                             api=episode_api(description), limits=replace(DEFAULT_LIMITS, max_actions=step_budget),
                             description=description)

    def finish(self, prompt: RenderedPrompt, completion: Completion) -> PlanResult:
        """Run the completion's program in the sandbox; its pick_place and sweep calls become the plan."""
        if not isinstance(prompt, ProgramPrompt):
            raise TypeError("CapPlanner.finish needs the ProgramPrompt its render made")
        source = without_fences(completion.text)
        outcome = run_program(source, prompt.api, prompt.limits)
        plan = plan_from_outcome(outcome, source, prompt.description, cut=completion.finish_reason == "length")
        return PlanResult(prompt, completion, plan, program=program_record(outcome))

    def write(self, plan: WrittenPlan, rules: PlanRules | None) -> str:
        """`plan` as a program would do it: one literal call per action, after its reasoning as comments."""
        from nlap_local.policy.cap.api import oracle_program

        return program_text(oracle_program(plan.actions), plan.reasoning)

    def constraint_record(self, prompt: RenderedPrompt) -> dict[str, Any]:
        """Whether the program grammar was enforced while decoding: only llguidance can (a server gets none)."""
        enforced = self.backend.capabilities.constraint if self.backend is not None else "none"
        return {"enforced_by": "llguidance" if enforced == "llguidance" else "none", "rules": "none",
                "grammar": "program"}

    def modes_record(self) -> dict[str, Any]:
        """The policy (ours) beside the NLaP modes it does not use."""
        return {**super().modes_record(), "policy": POLICY}


def without_fences(text: str) -> str:
    """The program inside a markdown fence, if the whole reply is one (a server's unconstrained habit);
    otherwise the text as it is. A grammar-constrained program never has one."""
    stripped = text.strip()
    for fence in FENCES:
        if stripped.startswith(fence) and stripped.endswith("```"):
            return stripped[len(fence):-3].rstrip() + "\n"
    return text


def leading_comments(source: str) -> tuple[str, ...]:
    """The reasoning: the text of the `#` comment lines before the first line of code."""
    out = []
    for line in source.splitlines():
        if line.strip().startswith("#"):
            out.append(line.strip()[1:].strip())
        elif line.strip():
            break
    return tuple(text for text in out if text)


def plan_from_outcome(outcome: ProgramOutcome, source: str, description: EpisodeDescription, *,
                      cut: bool = False) -> ParsedPlan:
    """The plan a program's run gives: its actions, or why there are none (classified, with the line)."""
    reasoning = leading_comments(source)
    if not outcome.ok:
        where = f" at line {outcome.line}" if outcome.line else ""
        tail = " (the output was cut off at max_tokens)" if cut else ""
        failure = PROGRAM_REJECTED if outcome.status == REJECTED else PROGRAM_ERROR
        return ParsedPlan(reasoning, (), f"{failure} ({outcome.rule}){where}: {outcome.message}{tail}",
                          failure=failure)
    try:
        actions = actions_from_calls(outcome.calls, description)
    except ValueError as exc:  # an action call the API itself refuses (its checks ran during the program)
        return ParsedPlan(reasoning, (), f"{PROGRAM_ERROR} (api): {exc}", failure=PROGRAM_ERROR)
    if not actions:
        return ParsedPlan(reasoning, (), "the program called neither pick_place nor sweep")
    return ParsedPlan(reasoning, tuple(action_from_dict(a) for a in actions))


def program_record(outcome: ProgramOutcome) -> dict[str, Any]:
    """What the transcript keeps of a program's run: how it ended and what it cost."""
    return {"status": outcome.status, "rule": outcome.rule, "line": outcome.line, "message": outcome.message,
            "statements": outcome.statements, "iterations": outcome.iterations,
            "api_calls": len(outcome.calls), "actions": len(outcome.actions),
            "seconds": round(outcome.seconds, 4)}
