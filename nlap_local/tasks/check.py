"""`check_task`: the conformance checks a task must pass, for a task author and for the test suite."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

from nlap_local.env.actions import PICK_AND_PLACE, SWEEP
from nlap_local.tasks.base import Task
from nlap_local.tasks.spec import PLACEHOLDER, EpisodeSpec, ImageSegment

CHECKS = ("metadata", "deterministic", "prompt", "oracle")


@dataclass(frozen=True)
class CheckResult:
    """One check of one task (at one level and seed where it applies): passed, or why not."""

    check: str
    level: str | None
    seed: int | None
    ok: bool
    detail: str = ""


@dataclass
class TaskReport:
    """Every check `check_task` ran on one task."""

    task: str
    results: list[CheckResult] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.results)

    @property
    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if not r.ok]

    def add(self, check: str, problems: Sequence[str], level: str | None = None, seed: int | None = None) -> None:
        self.results.append(CheckResult(check, level, seed, not problems, "; ".join(problems)))


def check_task(task_or_name: Task | str, levels: Sequence[str] | None = None, seeds: Sequence[int] = (0, 1, 2), *,
               simulate: bool = True) -> TaskReport:
    """Run the conformance checks on a task: a registered one by id, number or alias, or an instance.

    * metadata: id, number, title, a version >= 1, a known primitive, levels that the registry's level table
      (`tasks_at`) agrees with, and the step budget of spec 5.0 (the oracle's steps plus VIMA's two);
    * deterministic (per level): the same seed gives the same episode, other seeds give other episodes;
    * prompt (per level and seed): every placeholder has its asset and the reverse, assets show objects of
      the episode, goals and distractors name objects of the episode;
    * oracle (per level and seed, `simulate`; builds the episode in PyBullet): not done at build, and the
      privileged oracle succeeds within the step budget.
    """
    from nlap_local.tasks import TASKS, canonical, get_task, tasks_at
    from nlap_local.tasks.pools import LEVEL_NAMES

    if isinstance(task_or_name, Task):
        task, task_id = task_or_name, task_or_name.id
    else:
        task_id = canonical(task_or_name)
        task = get_task(task_id)
    report = TaskReport(task_id)
    level_tasks = {level: tasks_at(level) for level in LEVEL_NAMES}
    report.add("metadata", _metadata_problems(task, task_id, tuple(TASKS), level_tasks))
    for level in levels or task.levels:
        if level not in task.levels or level not in LEVEL_NAMES:
            report.add("metadata", [f"the task does not exist at {level} (its levels: {', '.join(task.levels)})"],
                       level)
            continue
        report.add("deterministic", _determinism_problems(task, level, seeds), level)
        for seed in seeds:
            spec = task.sample(seed, level)
            report.add("prompt", _prompt_problems(spec), level, seed)
            if simulate:
                report.add("oracle", _oracle_problems(task, spec), level, seed)
    return report


def _metadata_problems(task: Task, task_id: str, ids: Sequence[str],
                       level_tasks: dict[str, tuple[str, ...]]) -> list[str]:
    # getattr: a task under construction may lack a class attribute; that is a finding, not a crash
    problems = []
    if task.id != task_id:
        problems.append(f"its id {task.id!r} is not its registry name {task_id!r}")
    if task_id not in ids:
        problems.append(f"{task_id!r} is not in the task registry (nlap_local/tasks/__init__.py)")
    elif getattr(task, "number", None) != ids.index(task_id) + 1:
        problems.append(f"its number should be {ids.index(task_id) + 1} (its place in the registry)")
    if not getattr(task, "title", ""):
        problems.append("it has no title")
    version = getattr(task, "version", None)
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        problems.append(f"its version must be an integer >= 1, not {version!r}")
    if task.primitive not in (PICK_AND_PLACE, SWEEP):
        problems.append(f"unknown primitive {task.primitive!r}")
    registered = tuple(lv for lv, tasks in level_tasks.items() if task_id in tasks)
    if not task.levels or list(task.levels) != [lv for lv in level_tasks if lv in task.levels]:
        problems.append(f"its levels {task.levels} are not some of {', '.join(level_tasks)} in that order")
    elif task_id in ids and set(task.levels) != set(registered):
        problems.append(f"its levels {task.levels} are not its registered class's {registered}")
    if task.step_budget != task.oracle_max_steps + 2:
        problems.append(f"step budget {task.step_budget} is not the oracle's {task.oracle_max_steps} + 2")
    return problems


def _determinism_problems(task: Task, level: str, seeds: Sequence[int]) -> list[str]:
    problems = []
    for seed in seeds:
        first, again = task.sample(seed, level), task.sample(seed, level)
        if first != again or asdict(first) != asdict(again):
            problems.append(f"seed {seed} sampled two different episodes")
    base = task.sample(seeds[0] if seeds else 0, level)
    others = [task.sample(s, level) for s in range(1000, 1004)]
    if all(o.objects == base.objects for o in others):
        problems.append("five different seeds sampled the same objects")
    return problems


def _prompt_problems(spec: EpisodeSpec) -> list[str]:
    problems = []
    prompt = spec.prompt
    placeholders = PLACEHOLDER.findall(prompt.text)
    assets = {a.name for a in prompt.assets}
    if set(placeholders) != assets:
        problems.append(f"placeholders {sorted(set(placeholders))} but assets {sorted(assets)}")
    rest = PLACEHOLDER.sub("", prompt.text)
    if "{" in rest or "}" in rest:
        problems.append("a brace outside a placeholder")
    if [s.name for s in prompt.segments if isinstance(s, ImageSegment)] != placeholders:
        problems.append("the image segments are not the placeholders in reading order")
    keys = {o.key for o in spec.objects}
    for asset in prompt.assets:
        if asset.kind not in ("object", "scene"):
            problems.append(f"asset {asset.name} has the unknown kind {asset.kind!r}")
        elif (len(asset.objects) != 1) if asset.kind == "object" else not asset.objects:
            problems.append(f"asset {asset.name} ({asset.kind}) shows {len(asset.objects)} objects")
        problems += [f"asset {asset.name} shows {o.key!r}, which is not in the episode"
                     for o in asset.objects if o.key not in keys and not o.key.startswith("prompt_")]
    for goal in spec.goals:
        if goal.obj not in keys:
            problems.append(f"a goal moves {goal.obj!r}, which is not in the episode")
        problems += [f"a goal of {goal.obj!r} refers to {t.of!r}, which is not in the episode"
                     for t in goal.targets if t.of is not None and t.of not in keys]
    if not set(spec.distractors) <= keys:
        problems.append(f"distractors {sorted(set(spec.distractors) - keys)} are not in the episode")
    return problems


def _oracle_problems(task: Task, spec: EpisodeSpec) -> list[str]:
    with task.build(spec) as episode:
        if episode.result.success or episode.result.failure:
            return [f"done at build: {episode.result.reason}"]
        actions = episode.run_oracle()
        if not episode.result.success:
            return [f"the oracle failed after {len(actions)} actions: {episode.result.reason}"]
        if not 1 <= len(actions) <= spec.step_budget:
            return [f"the oracle needed {len(actions)} actions; the budget is {spec.step_budget}"]
    return []
