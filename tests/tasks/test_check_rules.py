"""`check_task`'s every finding, word for word, on tasks and specs made to break one rule each (no simulator)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import pytest

from nlap_local.env.actions import StepResult
from nlap_local.tasks import TASK_IDS, get_task
from nlap_local.tasks.check import (
    CheckResult,
    TaskReport,
    _determinism_problems,
    _metadata_problems,
    _oracle_problems,
    _prompt_problems,
    check_task,
)
from nlap_local.tasks.rotate import Rotate
from nlap_local.tasks.spec import EpisodeSpec, Goal, ObjectSpec, Prompt, PromptAsset, TablePose, Target

LEVELS = {"L1": ("rotate", "other"), "L2": ("rotate",), "L3": ("rotate",), "L4": ()}
IDS = ("other", "rotate")


class Task(Rotate):
    """rotate, with the registry's number of the two-task registry above."""

    number = 2
    levels = ("L1", "L2", "L3")


def metadata(task: Rotate, task_id: str = "rotate", ids: tuple[str, ...] = IDS) -> list[str]:
    return _metadata_problems(task, task_id, ids, LEVELS)


def test_a_task_that_keeps_every_metadata_rule_has_no_finding() -> None:
    assert metadata(Task()) == []


@pytest.mark.parametrize(("attrs", "finding"), [
    ({"id": "turn"}, "its id 'turn' is not its registry name 'rotate'"),
    ({"number": 1}, "its number should be 2 (its place in the registry)"),
    ({"title": ""}, "it has no title"),
    ({"version": 0}, "its version must be an integer >= 1, not 0"),
    ({"version": True}, "its version must be an integer >= 1, not True"),
    ({"version": "2"}, "its version must be an integer >= 1, not '2'"),
    ({"primitive": "grasp"}, "unknown primitive 'grasp'"),
    ({"levels": ()}, "its levels () are not some of L1, L2, L3, L4 in that order"),
    ({"levels": ("L2", "L1")}, "its levels ('L2', 'L1') are not some of L1, L2, L3, L4 in that order"),
    ({"levels": ("L1", "L2")}, "its levels ('L1', 'L2') are not its registered class's ('L1', 'L2', 'L3')"),
    ({"step_budget": 9}, "step budget 9 is not the oracle's 3 + 2"),
])
def test_each_metadata_rule_names_what_is_wrong(attrs: dict[str, Any], finding: str) -> None:
    assert metadata(type("Broken", (Task,), attrs)()) == [finding]


def test_a_task_missing_from_the_registry_is_named_and_its_number_not_checked() -> None:
    assert metadata(Task(), ids=("other",)) == ["'rotate' is not in the task registry (nlap_local/tasks/__init__.py)"]
    stranger = type("Stranger", (Task,), {"id": "stranger", "levels": ("L1",)})()
    assert metadata(stranger, "stranger") == ["'stranger' is not in the task registry (nlap_local/tasks/__init__.py)"]


def test_a_task_without_a_title_or_version_attribute_is_a_finding_not_a_crash() -> None:
    bare = Task()
    for name in ("title", "version", "number"):
        object.__setattr__(bare, name, None)
    assert metadata(bare) == ["its number should be 2 (its place in the registry)", "it has no title",
                              "its version must be an integer >= 1, not None"]


def spec(shift: int = 0, **changes: Any) -> EpisodeSpec:
    a = ObjectSpec("a", "block", "red", TablePose(0.3 + shift / 100, 0.0), (0.05, 0.05, 0.05))
    b = ObjectSpec("b", "bowl", "blue", TablePose(0.5, 0.2), (0.1, 0.1, 0.05))
    prompt = Prompt("Put {a} into {b}.", "Put {a} into {b}.",
                    (PromptAsset("a", "object", (a,)), PromptAsset("b", "scene", (b,))))
    base = EpisodeSpec("t", "L1", shift, "pick_and_place", 4, (a, b), prompt, (Goal("a", (Target(of="b"),)),), ("b",))
    return replace(base, **changes)


def prompt(text: str, *assets: PromptAsset) -> Prompt:
    return Prompt(text, text, assets)


def test_a_well_formed_spec_has_no_prompt_finding() -> None:
    assert _prompt_problems(spec()) == []
    helper = ObjectSpec("prompt_helper", "block", "red", TablePose(0.5, 0.0), (0.05, 0.05, 0.05))
    assert _prompt_problems(spec(prompt=prompt("{s}", PromptAsset("s", "scene", (helper,))))) == []


@pytest.mark.parametrize(("changes", "findings"), [
    ({"prompt": prompt("Put {a} into {c}.", *spec().prompt.assets)},
     ["placeholders ['a', 'c'] but assets ['a', 'b']"]),
    ({"prompt": prompt("Put {a} into {b} }.", *spec().prompt.assets)}, ["a brace outside a placeholder"]),
    ({"prompt": prompt("Put {a} into { b}.", *spec().prompt.assets)},
     ["placeholders ['a'] but assets ['a', 'b']", "a brace outside a placeholder"]),
    ({"prompt": prompt("{a}", PromptAsset("a", "video", ()))}, ["asset a has the unknown kind 'video'"]),
    ({"prompt": prompt("{a}", PromptAsset("a", "object", spec().objects))}, ["asset a (object) shows 2 objects"]),
    ({"prompt": prompt("{a}", PromptAsset("a", "object", ()))}, ["asset a (object) shows 0 objects"]),
    ({"prompt": prompt("{s}", PromptAsset("s", "scene", ()))}, ["asset s (scene) shows 0 objects"]),
    ({"prompt": prompt("{s}", PromptAsset("s", "scene", (replace(spec().objects[0], key="ghost"),)))},
     ["asset s shows 'ghost', which is not in the episode"]),
    ({"goals": (Goal("ghost", (Target(of="b"),)),)}, ["a goal moves 'ghost', which is not in the episode"]),
    ({"goals": (Goal("a", (Target(of="b"), Target(of="ghost"), Target(0.5, 0.0))),)},
     ["a goal of 'a' refers to 'ghost', which is not in the episode"]),
    ({"distractors": ("b", "ghost", "spook")}, ["distractors ['ghost', 'spook'] are not in the episode"]),
    ({"distractors": ("a", "b")}, []),
    ({"prompt": prompt("Put {a} into {b} {", *spec().prompt.assets)}, ["a brace outside a placeholder"]),
])
def test_each_prompt_rule_names_what_is_wrong(changes: dict[str, Any], findings: list[str]) -> None:
    assert _prompt_problems(spec(**changes)) == findings


@dataclass
class Sampler:
    """A task whose sample() is scripted: `vary` (a seed changes the episode) and `stable` (the same seed twice)."""

    vary: bool = True
    stable: bool = True
    calls: int = 0

    def sample(self, seed: int, level: str) -> EpisodeSpec:
        self.calls += 1
        return spec(seed if self.vary else 0, seed=seed if self.stable else self.calls)


def test_determinism_findings() -> None:
    assert _determinism_problems(Sampler(), "L1", (0, 1)) == []  # type: ignore[arg-type]
    assert _determinism_problems(Sampler(stable=False), "L1", (0, 1)) == [  # type: ignore[arg-type]
        "seed 0 sampled two different episodes", "seed 1 sampled two different episodes"]
    assert _determinism_problems(Sampler(vary=False), "L1", (0,)) == [  # type: ignore[arg-type]
        "five different seeds sampled the same objects"]
    sampler = Sampler()
    assert _determinism_problems(sampler, "L2", ()) == [] and sampler.calls == 5  # type: ignore[arg-type]


@dataclass
class OddOne:
    """A sampler whose episodes are all alike but for one seed's."""

    odd: int

    def sample(self, seed: int, level: str) -> EpisodeSpec:
        return spec(1 if seed == self.odd else 0)


def test_determinism_compares_the_first_seed_with_others_or_seed_0_without_seeds() -> None:
    assert _determinism_problems(OddOne(odd=0), "L1", (5,)) == [  # type: ignore[arg-type]
        "five different seeds sampled the same objects"]
    assert _determinism_problems(OddOne(odd=5), "L1", (5,)) == []  # type: ignore[arg-type]
    assert _determinism_problems(OddOne(odd=1), "L1", ()) == [  # type: ignore[arg-type]
        "five different seeds sampled the same objects"]
    assert _determinism_problems(OddOne(odd=0), "L1", ()) == []  # type: ignore[arg-type]


def test_a_task_class_without_a_number_is_a_finding_not_a_crash() -> None:
    from nlap_local.tasks.base import Task as Base

    numberless = type("Numberless", (Base,), {"id": "rotate", "title": "t", "version": 1, "oracle_max_steps": 1})()
    assert metadata(numberless) == ["its number should be 2 (its place in the registry)"]
    bare = type("Bare", (Base,), {"id": "rotate", "number": 2, "oracle_max_steps": 1})()  # no title, no version
    assert metadata(bare) == ["it has no title", "its version must be an integer >= 1, not None"]


class Episode:
    """What _oracle_problems reads of a built episode: its verdict and the oracle's actions."""

    def __init__(self, at_build: StepResult, after: StepResult, actions: int) -> None:
        self.result, self.after, self.actions = at_build, after, actions
        self.closed = False

    def run_oracle(self) -> list[str]:
        self.result = self.after
        return ["action"] * self.actions

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.closed = True


class Built(Task):
    """Builds a fresh copy of `episode` for every spec."""

    def __init__(self, episode: Episode) -> None:
        self.script = episode
        self.built: list[Episode] = []

    def build(self, spec: EpisodeSpec) -> Episode:  # type: ignore[override]
        self.built.append(Episode(self.script.result, self.script.after, self.script.actions))
        return self.built[-1]


PENDING, DONE = StepResult(False, False, "0 of 1 goals achieved"), StepResult(True, False, "all goals achieved", 2)


@pytest.mark.parametrize(("episode", "findings"), [
    (Episode(PENDING, DONE, 2), []),
    (Episode(PENDING, DONE, 4), []),
    (Episode(DONE, DONE, 0), ["done at build: all goals achieved"]),
    (Episode(StepResult(False, True, "'a' left the workspace"), DONE, 0), ["done at build: 'a' left the workspace"]),
    (Episode(PENDING, StepResult(False, True, "step budget of 4 used up", 4), 4),
     ["the oracle failed after 4 actions: step budget of 4 used up"]),
    (Episode(PENDING, DONE, 5), ["the oracle needed 5 actions; the budget is 4"]),
    (Episode(PENDING, DONE, 0), ["the oracle needed 0 actions; the budget is 4"]),
])
def test_oracle_findings(episode: Episode, findings: list[str]) -> None:
    task = Built(episode)
    assert _oracle_problems(task, spec()) == findings
    assert [e.closed for e in task.built] == [True]


def test_a_report_is_ok_only_without_findings_and_joins_them() -> None:
    report = TaskReport("t")
    report.add("metadata", [])
    assert report.ok and report.failures == []
    report.add("prompt", ["one", "two"], "L1", 3)
    assert report.results == [CheckResult("metadata", None, None, True, ""),
                              CheckResult("prompt", "L1", 3, False, "one; two")]
    assert not report.ok and report.failures == [report.results[1]]


def test_check_task_runs_each_check_per_level_and_seed() -> None:
    report = check_task(Built(Episode(PENDING, DONE, 2)), levels=["L1", "L4"], seeds=(0, 1))
    assert report.task == "rotate"
    assert [(r.check, r.level, r.seed, r.ok) for r in report.results] == [
        ("metadata", None, None, False),  # Task's number is the two-task registry's, not the real one
        ("deterministic", "L1", None, True),
        ("prompt", "L1", 0, True), ("oracle", "L1", 0, True), ("prompt", "L1", 1, True), ("oracle", "L1", 1, True),
        ("metadata", "L4", None, False)]
    assert report.results[-1].detail == "the task does not exist at L4 (its levels: L1, L2, L3)"
    assert report.results[0].detail == f"its number should be {TASK_IDS.index('rotate') + 1} (its place in the registry)"


class Recorded(Rotate):
    """rotate, recording the seeds it is sampled with."""

    def __init__(self) -> None:
        self.seeds: list[int] = []

    def sample(self, seed: int, level: str) -> EpisodeSpec:
        self.seeds.append(seed)
        return super().sample(seed, level)


def test_check_task_samples_each_seed_and_goes_on_past_an_unknown_level() -> None:
    task = Recorded()
    report = check_task(task, levels=["L9", "L1"], seeds=(3, 7), simulate=False)
    assert [(r.check, r.level, r.seed) for r in report.results] == [
        ("metadata", None, None), ("metadata", "L9", None), ("deterministic", "L1", None),
        ("prompt", "L1", 3), ("prompt", "L1", 7)]
    assert task.seeds[-2:] == [3, 7]  # after the determinism check's own samples


def test_check_task_by_name_checks_every_level_and_skips_the_simulator_when_asked() -> None:
    report = check_task("rotate", seeds=(0,), simulate=False)
    assert report.task == "rotate" and report.ok
    assert [(r.check, r.level, r.seed) for r in report.results] == [
        ("metadata", None, None), ("deterministic", "L1", None), ("prompt", "L1", 0),
        ("deterministic", "L2", None), ("prompt", "L2", 0), ("deterministic", "L3", None), ("prompt", "L3", 0)]
    assert check_task(str(get_task("rotate").number), seeds=(0,), simulate=False).task == "rotate"
    unknown = check_task("rotate", levels=["L9"], seeds=(0,), simulate=False)
    assert [(r.check, r.level, r.detail) for r in unknown.results[1:]] == [
        ("metadata", "L9", "the task does not exist at L9 (its levels: L1, L2, L3)")]
