"""The policy protocol: how a policy is driven round by round, what one episode's run returns, and a round."""

from __future__ import annotations

from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend, Completion, GenerationRequest
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.description import EpisodeDescription
    from nlap_local.policy.execute import Actuator, Outcome, StepRecord
    from nlap_local.policy.nlap import Planner, PlanResult, WrittenPlan

# A policy's episode as a generator: it yields (planner, requests) once per round (one request, or N for
# self-consistency), takes their completions (or the backend's exceptions) sent back in order, and returns its
# PolicyRun. One driver runs it alone, another runs K episodes' requests together.
Answers = Sequence["Completion | BaseException"]
PolicySteps = Generator[tuple["Planner", tuple["GenerationRequest", ...]], Answers, "PolicyRun"]


@dataclass(frozen=True)
class PolicyRun:
    """What a policy did with one episode: the (summed) plan result, the outcome, the closed loop's rounds and
    where its time went ("plan": the model, "execute": the rest)."""

    result: PlanResult
    outcome: Outcome
    rounds: tuple[Round, ...] = ()
    seconds: dict[str, float] = field(default_factory=dict)


class Policy(Protocol):
    """Plans and acts on one episode through an Actuator, asking its planner's backend as it goes."""

    planner: Planner

    def steps(self, view: EpisodeView, description: EpisodeDescription, actuator: Actuator,
              redescribe: Callable[[], EpisodeDescription]) -> PolicySteps:
        """The episode as a generator (see PolicySteps); `redescribe` describes the table as it is now."""
        ...

    def perfect_backend(self, plan: WrittenPlan, description: EpisodeDescription, view: EpisodeView,
                        model_id: str) -> Backend:
        """A scripted backend that answers as this policy's model would if it wrote `plan` (perfect text)."""
        ...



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
