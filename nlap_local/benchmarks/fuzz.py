"""Fuzzed model output: arbitrary and adversarial text through the planner's parse -> validate -> map -> execute.

Every case must end as a classified outcome (success or one reason of the taxonomy); an exception that
escapes the episode is counted as a crash with its type and message. Episodes are sampled and described
once per task; a text that parses into a plan runs on a fresh build of its episode (as `run_episode` does).
"""

from __future__ import annotations

import json
import random
import resource
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from nlap_local.policy.nlap import Planner, PlannerConfig, RenderedPrompt

if TYPE_CHECKING:
    from nlap_local.env.view import TaskFacts
    from nlap_local.perception.description import EpisodeDescription

FUZZ_TASKS = ("visual_manipulation", "sweep_without_exceeding")  # one of each primitive
KINDS = ("truncated", "wrong_types", "nonfinite", "huge", "unknown_ids", "negative", "many_actions", "nested",
         "bytes", "echo", "garbage", "mutated", "prefix_mode", "near_perfect")
CRASH = "crash"


@dataclass
class FuzzEpisode:
    """One sampled and described episode, reused by every case that targets it."""

    task: str
    level: str
    seed: int
    facts: TaskFacts
    description: EpisodeDescription
    oracle_actions: tuple[dict[str, Any], ...] = ()  # the oracle's plan in LLM space (eval.perfect)
    prompts: dict[str, RenderedPrompt] = field(default_factory=dict)

    @property
    def scene_ids(self) -> tuple[int, ...]:
        return self.description.scene_ids


@dataclass(frozen=True)
class CaseResult:
    kind: str
    outcome: str  # "success", a taxonomy reason, or "crash"
    executed: bool
    error: str | None = None  # the escaped exception, one line
    check_crash: str | None = None  # an exception raised by the backend-side constraint check


def load_episodes(tasks: tuple[str, ...] = FUZZ_TASKS, seed: int = 0) -> list[FuzzEpisode]:
    """Sample, build and describe each task's episode once."""
    from nlap_local.eval.benches import get_bench
    from nlap_local.eval.perfect import oracle_plan
    from nlap_local.perception import describe

    kit = get_bench("kit")
    out = []
    for task_id in tasks:
        level = kit.levels(task_id)[0]
        with kit.open(task_id, level, seed) as episode:
            view, privileged = episode.view, episode.privileged
            assert privileged is not None  # the kit's own bench always has it
            description = describe(view, privileged=privileged)
            plan = oracle_plan(privileged, description, view.facts.primitive)
        out.append(FuzzEpisode(task_id, level, seed, view.facts, description, plan.actions))
    return out


def prompt_for(episode: FuzzEpisode, mode: str) -> RenderedPrompt:
    """The rendered prompt (and its constraint) of `episode` in reasoning `mode`, made once."""
    from nlap_local.backends.scripted import ScriptedBackend

    if mode not in episode.prompts:  # render never calls the backend; run_case does plan's two halves itself
        planner = Planner(ScriptedBackend([]), PlannerConfig(reasoning_mode=mode))
        episode.prompts[mode] = planner.render(episode.description, episode.facts)
    return episode.prompts[mode]


def run_case(episode: FuzzEpisode, text: str, mode: str = "field", kind: str = "any") -> CaseResult:
    """One text as a model's answer, through what `Planner.plan` and `run_episode` do with it: the backend's
    constraint check (every backend validates its completion), parse with the structural schema, then
    execute on a fresh build of the episode when it parsed into a plan."""
    from nlap_local.eval.audit import actuator
    from nlap_local.eval.benches import get_bench
    from nlap_local.policy.execute import Actuator, Outcome
    from nlap_local.policy.parse import parse_plan

    prompt = prompt_for(episode, mode)
    check_crash = None
    try:
        prompt.constraint.check(text)
    except Exception as exc:  # counted, not raised
        check_crash = _one_line(exc)
    try:
        plan = parse_plan(text, prompt.constraint.reasoning)
        if not plan.valid:
            outcome: Outcome = Actuator(None).execute(plan, episode.description.id_to_segm)  # type: ignore[arg-type]
            return CaseResult(kind, outcome.reason or "success", False, None, check_crash)
        with get_bench("kit").open(episode.task, episode.level, episode.seed) as built:
            outcome = actuator(built).execute(plan, episode.description.id_to_segm)
        return CaseResult(kind, "success" if outcome.success else str(outcome.reason), True, None, check_crash)
    except Exception as exc:  # the point is to count what escapes
        return CaseResult(kind, CRASH, False, _one_line(exc), check_crash)


def _one_line(exc: BaseException) -> str:
    return traceback.format_exception_only(type(exc), exc)[-1].strip()[:300]


# --- the generator ------------------------------------------------------------------------------------------

def _action(rng: random.Random, ids: tuple[int, ...], primitive: str) -> dict[str, Any]:
    return {"action_type": primitive if rng.random() < 0.8 else rng.choice(("pick_and_place", "sweep")),
            "target_object_id": rng.choice(ids) if ids and rng.random() < 0.8 else rng.randint(-5, 50),
            "rotation": rng.randint(-180, 180),
            "from": {"x": rng.randint(0, 2048), "y": rng.randint(0, 1024)},
            "to": {"x": rng.randint(0, 2048), "y": rng.randint(0, 1024)}}


def _plan(rng: random.Random, ep: FuzzEpisode, n: int | None = None) -> dict[str, Any]:
    n = rng.randint(1, 4) if n is None else n
    return {"reasoning": ["step one", "step two"],
            "actions": [_action(rng, ep.scene_ids, ep.facts.primitive) for _ in range(n)]}


WEIRD_VALUES: tuple[Any, ...] = (None, True, False, "12", "", [], {}, [1, 2], {"x": 1}, -0.0, 1.5, "NaN", 10**30,
                                 -(10**30), 1e308, -1e308, 5e-324, "\ud800", "\x00")
NONFINITE = ("NaN", "Infinity", "-Infinity", "1e400", "-1e400", "1e999999")
HUGE = ("1" * 400, "-" + "9" * 350, "1" * 5000, "1e308", "123456789012345678901234567890", "1.7976931348623157e308",
        "4.9e-324", "1" * 20 + ".5")


def _dumps(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, allow_nan=True)


def _replace_number(text: str, rng: random.Random, literals: tuple[str, ...]) -> str:
    """Swap one or more numbers of a JSON text for raw literals (which json.dumps could not write)."""
    import re

    spans = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?", text)]
    if not spans:
        return text
    chosen = sorted(rng.sample(spans, k=min(len(spans), rng.randint(1, 3))), reverse=True)
    for a, b in chosen:
        text = text[:a] + rng.choice(literals) + text[b:]
    return text


def _set_random_field(rng: random.Random, plan: dict[str, Any], value: Any) -> None:
    action = rng.choice(plan["actions"])
    key = rng.choice(("action_type", "target_object_id", "rotation", "from", "to", "x", "y", "extra"))
    end = action[rng.choice(("from", "to"))]
    if key in ("x", "y") and isinstance(end, dict):
        end[key] = value
    elif key in ("extra", "x", "y"):
        action["extra"] = value
    else:
        action[key] = value


def generate(rng: random.Random, ep: FuzzEpisode, kind: str) -> tuple[str, str]:
    """One adversarial text of `kind` for episode `ep`, and the reasoning mode to plan it in."""
    plan = _plan(rng, ep)
    text = _dumps(plan)
    if kind == "truncated":
        text = text[: rng.randint(0, len(text))]
    elif kind == "wrong_types":
        for _ in range(rng.randint(1, 3)):
            _set_random_field(rng, plan, rng.choice(WEIRD_VALUES))
        if rng.random() < 0.2:
            plan = rng.choice([{"actions": rng.choice(WEIRD_VALUES)}, {"reasoning": rng.choice(WEIRD_VALUES),
                                                                        "actions": plan["actions"]}])
        text = _dumps(plan)
    elif kind == "nonfinite":
        text = _replace_number(text, rng, NONFINITE)
    elif kind == "huge":
        text = _replace_number(text, rng, HUGE)
    elif kind == "unknown_ids":
        for a in plan["actions"]:
            a["target_object_id"] = rng.choice((-1, 0, 999, 2**31, -(2**63), 10**18, 7.0, 1e20))
        text = _dumps(plan)
    elif kind == "negative":
        for a in plan["actions"]:
            for end in ("from", "to"):
                a[end] = {"x": rng.uniform(-1e6, 3000), "y": rng.uniform(-1e6, 2000)}
            a["rotation"] = rng.choice((-1e9, -720, 1e12, 359.999, -180.5))
        text = _dumps(plan)
    elif kind == "many_actions":
        text = _dumps(_plan(rng, ep, rng.choice((50, 500, 3000))))
    elif kind == "nested":
        depth = rng.choice((50, 500, 990, 5000, 100000))
        inner = rng.choice(("[", '{"a":', '{"actions":['))
        closing = {"[": "]", '{"a":': "}", '{"actions":[': "]}"}[inner]
        core = inner * depth + "1" + closing * (depth if rng.random() < 0.7 else depth // 2)
        text = rng.choice((core, '{"actions": [' + core + "]}", _dumps(plan)[:-1] + ', "x": ' + core + "}",
                           '{"reasoning": ' + core + ', "actions": ' + _dumps(plan["actions"]) + "}"))
    elif kind == "bytes":
        raw = bytearray(text.encode())
        for _ in range(rng.randint(1, 8)):
            raw.insert(rng.randint(0, len(raw)), rng.randint(0x80, 0xFF))
        if rng.random() < 0.3:
            raw = bytearray(rng.randbytes(rng.randint(0, 300)))
        text = raw.decode("utf-8", errors=rng.choice(("replace", "surrogateescape")))
    elif kind == "echo":
        prompt = prompt_for(ep, "field")
        echoed = prompt.system + "\n" + prompt.user
        cut = rng.randint(0, len(echoed))
        text = rng.choice((echoed, echoed[:cut], echoed[cut:] + text, text + echoed[:cut], echoed + "```json\n" + text))
    elif kind == "garbage":
        alphabet = '{}[]":,0123456789.-eE nulltruefalsx\\"\n\t' + "actions reasoning from to x y"
        text = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 400)))
    elif kind == "mutated":
        chars = list(text)
        for _ in range(rng.randint(1, 6)):
            op = rng.randint(0, 2)
            i = rng.randint(0, max(0, len(chars) - 1))
            if op == 0 and chars:
                del chars[i]
            elif op == 1:
                chars.insert(i, rng.choice('{}[]":,0-.e'))
            elif chars:
                chars[i] = rng.choice('{}[]":,0-.e\\')
        text = "".join(chars)
    elif kind == "near_perfect":  # the oracle's plan: as is, jittered, reordered or repeated past the budget
        actions = [dict(a) for a in ep.oracle_actions]
        choice = rng.randint(0, 3)
        if choice == 1:
            for a in actions:
                a["to"] = {"x": a["to"]["x"] + rng.randint(-150, 150), "y": a["to"]["y"] + rng.randint(-80, 80)}
        elif choice == 2:
            rng.shuffle(actions)
            actions = actions[: rng.randint(1, len(actions))]
        elif choice == 3:
            actions = actions[:1] * (ep.facts.step_budget + 2)
        text = _dumps({"reasoning": ["copy the oracle"], "actions": actions or list(ep.oracle_actions)})
    elif kind == "prefix_mode":
        body = _dumps({"actions": plan["actions"]})
        text = rng.choice(("1. think\n```json\n" + body, "1. think\n" + body, "```json\n```json\n" + body,
                           "1. x\n```json\n" + body[: rng.randint(0, len(body))], "```json\n" + body + "\n```"))
        return text, "prefix"
    return text, "field" if rng.random() < 0.9 else "prefix"


# --- the runner ----------------------------------------------------------------------------------------------

@dataclass
class FuzzReport:
    cases: int = 0
    executed: int = 0
    outcomes: Counter[str] = field(default_factory=Counter)
    by_kind: Counter[str] = field(default_factory=Counter)
    crashes: list[dict[str, str]] = field(default_factory=list)
    check_crashes: list[dict[str, str]] = field(default_factory=list)
    peak_rss_mb: float = 0.0
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"cases": self.cases, "executed": self.executed, "crashes": len(self.crashes),
                "outcomes": dict(sorted(self.outcomes.items())), "by_kind": dict(sorted(self.by_kind.items())),
                "crash_examples": self.crashes[:20], "constraint_check_crashes": len(self.check_crashes),
                "constraint_check_crash_types": dict(Counter(c["error"].split(":")[0] for c in self.check_crashes)),
                "peak_rss_mb": round(self.peak_rss_mb, 1),
                "wall_s": round(self.wall_s, 1)}


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(cases: int, seed: int = 0, episodes: list[FuzzEpisode] | None = None) -> FuzzReport:
    """`cases` generated texts, spread over the kinds and the episodes; crashes recorded, never raised."""
    clock = time.perf_counter()
    episodes = episodes or load_episodes(seed=seed)
    rng = random.Random(seed)
    report = FuzzReport()
    for i in range(cases):
        kind = KINDS[i % len(KINDS)]
        ep = episodes[rng.randrange(len(episodes))]
        text, mode = generate(rng, ep, kind)
        result = run_case(ep, text, mode, kind)
        report.cases += 1
        report.executed += result.executed
        report.outcomes[result.outcome] += 1
        report.by_kind[kind] += 1
        if result.outcome == CRASH:
            report.crashes.append({"kind": kind, "error": result.error or "", "text": text[:200]})
        if result.check_crash:
            report.check_crashes.append({"kind": kind, "error": result.check_crash, "text": text[:200]})
    report.peak_rss_mb = peak_rss_mb()
    report.wall_s = time.perf_counter() - clock
    return report
