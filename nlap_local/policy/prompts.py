"""Prompt data files: conditions, Jinja templates with declared variables, and the per-task examples."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.core.errors import ConfigError
from nlap_local.core.paths import data_dir
from nlap_local.core.registry import unknown_name
from nlap_local.core.tomlfile import TableReader, load_toml

if TYPE_CHECKING:
    import jinja2

    from nlap_local.env.view import TaskFacts

EXAMPLE_KINDS = ("with_reasoning", "without_reasoning", "none")
POLICIES = ("nlap", "cap")  # the paper's reasoning plus coordinates, or our code-as-policies programs
REASONING_MODES = ("field", "prefix")
SAME_TASK = "same_task"  # PlannerConfig.example: show the episode's own task's example
# Our modes (not the paper's), added to a condition's name with "+": "cot+anchored+matching+sc5". The plain
# names take the orders measured best with Qwen2.5-Coder-0.5B on development seeds 5-6 (configs/modes-dev.toml,
# docs/planner.md): the id before its point, the table after the reasoning.
ANCHORS = ("none", "id", "point")  # free numbers; the id chosen, its point forced; the point chosen, its id forced
MATCHINGS = ("none", "first", "after")  # no table; the table before the reasoning; after it
MODIFIERS = {"anchored": ("anchor", "id"), "anchored-id": ("anchor", "id"), "anchored-point": ("anchor", "point"),
             "matching": ("matching", "after"), "matching-first": ("matching", "first"),
             "matching-after": ("matching", "after"), "closed": ("loop", "closed")}
LOOPS = ("open", "closed")  # every action planned at once (the paper's), or one at a time after each observation
SAMPLES_PREFIX = "sc"  # "sc5": self-consistency over 5 sampled answers
MAX_SAMPLES = 16


def prompts_dir() -> Path:
    """The prompts folder (`$NLAP_PROMPTS_DIR` overrides the checkout's `prompts/`)."""
    return data_dir("prompts")


@dataclass(frozen=True)
class Condition:
    """One prompt condition: which templates, whether and how the example is shown, the reasoning mode."""

    name: str
    description: str
    example: str  # one of EXAMPLE_KINDS
    reasoning_mode: str  # one of REASONING_MODES: the default; the planner may override it
    system_template: str
    user_template: str
    anchor: str = "none"  # one of ANCHORS: free coordinates (the paper's) or anchored, id or point first
    matching: str = "none"  # one of MATCHINGS: no table (the paper's), or the table before / after the reasoning
    samples: int = 1  # self-consistency: sampled answers voted on (1: one answer, the paper's)
    sample_temperature: float = 0.7  # the temperature of those samples (samples > 1 only)
    policy: str = "nlap"  # one of POLICIES: what the model writes (reasoning and coordinates, or a program)
    loop: str = "open"  # one of LOOPS: plan once (the paper's), or again after every action (policy.closed_loop)

    @property
    def ours(self) -> bool:
        """Whether a mode of ours (not in the paper's protocol) is on."""
        return (self.anchor != "none" or self.matching != "none" or self.samples > 1 or self.policy != "nlap"
                or self.loop != "open")


@dataclass(frozen=True)
class Example:
    """A solved episode of one task: its description text, its plan (LLM space) and its reasoning."""

    task: str
    level: str
    seed: int
    description: str
    actions: tuple[dict[str, Any], ...]
    reasoning: tuple[str, ...]
    matching: dict[str, Any] | None = None  # which scene object each prompt picture shows (ground truth)


def condition_names(root: Path | None = None) -> list[str]:
    """The conditions that exist: one TOML file each in prompts/conditions/."""
    return sorted(p.stem for p in ((root or prompts_dir()) / "conditions").glob("*.toml"))


def load_condition(name: str, root: Path | None = None) -> Condition:
    """Read prompts/conditions/<base>.toml and apply the name's "+" modifiers; unknown names suggest the closest."""
    from dataclasses import replace

    root = root or prompts_dir()
    base, *modifiers = name.split("+")
    path = root / "conditions" / f"{base}.toml"
    if not path.is_file():
        raise unknown_name("prompt condition", base, condition_names(root))
    data, text = load_toml(path)
    reader = TableReader(path, text, data)
    reader.check_keys(["description", "example", "reasoning_mode", "system_template", "user_template", "anchor",
                       "matching", "samples", "sample_temperature", "policy", "loop"])
    condition = Condition(name, reader.get("description", str, required=True),
                          reader.get("example", str, required=True), reader.get("reasoning_mode", str, "field"),
                          reader.get("system_template", str, "system"), reader.get("user_template", str, "episode"),
                          reader.get("anchor", str, "none"), reader.get("matching", str, "none"),
                          reader.get("samples", int, 1), float(reader.get("sample_temperature", (int, float), 0.7)),
                          reader.get("policy", str, "nlap"), reader.get("loop", str, "open"))
    for key, allowed in (("example", EXAMPLE_KINDS), ("reasoning_mode", REASONING_MODES), ("anchor", ANCHORS),
                         ("matching", MATCHINGS), ("policy", POLICIES), ("loop", LOOPS)):
        if getattr(condition, key) not in allowed:
            raise reader.fail(key, f"must be one of {', '.join(allowed)}")
    if not 1 <= condition.samples <= MAX_SAMPLES:
        raise reader.fail("samples", f"must be 1 .. {MAX_SAMPLES}")
    if not 0 < condition.sample_temperature <= 2:
        raise reader.fail("sample_temperature", "must be above 0 and at most 2")
    changes: dict[str, Any] = {}
    for modifier in modifiers:
        if modifier in MODIFIERS:
            key, value = MODIFIERS[modifier]
            if key in changes and changes[key] != value:
                raise ConfigError(f"Condition '{name}' sets {key} twice ('{modifier}').")
            changes[key] = value
        elif modifier.startswith(SAMPLES_PREFIX) and modifier[len(SAMPLES_PREFIX):].isdigit():
            changes["samples"] = int(modifier[len(SAMPLES_PREFIX):])
            if not 1 <= changes["samples"] <= MAX_SAMPLES:
                raise ConfigError(f"Condition '{name}': '{modifier}' asks for {changes['samples']} samples; "
                                  f"self-consistency takes 1 .. {MAX_SAMPLES}.")
        else:
            raise unknown_name("condition modifier", modifier, [*MODIFIERS, f"{SAMPLES_PREFIX}5"])
    if condition.policy != "nlap" and (changes.keys() - {"samples"} or condition.loop != "open"):
        raise ConfigError(f"Condition '{name}': anchored coordinates, the matching table and the closed loop shape "
                          f"an NLaP plan; a '{condition.policy}' condition writes a program.",
                          hint=f"Use '{base}' alone, or with self-consistency ('{base}+sc5').")
    condition = replace(condition, **changes)
    if condition.matching == "first" and condition.reasoning_mode == "prefix":
        raise ConfigError(f"Condition '{name}': in reasoning mode 'prefix' the free text always comes first; "
                          "use matching (the table after it).")
    return condition


@dataclass(frozen=True)
class Template:
    """A Jinja template file and the variables it declares (exactly the ones it may use)."""

    name: str
    source: str
    variables: frozenset[str]

    def render(self, values: dict[str, Any]) -> str:
        """Render with StrictUndefined; a missing or undeclared variable is a ConfigError."""
        import jinja2

        given = set(values)
        if given != self.variables:
            missing, extra = sorted(self.variables - given), sorted(given - self.variables)
            raise ConfigError(f"Prompt template '{self.name}' declares {sorted(self.variables)}; "
                              f"missing {missing}, undeclared {extra}.")
        try:
            return _compiled(self.source).render(**values)
        except jinja2.UndefinedError as exc:
            raise ConfigError(f"Prompt template '{self.name}': {exc.message}.") from exc


@lru_cache(maxsize=64)
def _compiled(source: str) -> jinja2.Template:
    # Compiling (1-6 ms a template here) is most of a render's time, and a source always compiles to the same code.
    import jinja2

    env = jinja2.Environment(undefined=jinja2.StrictUndefined, keep_trailing_newline=False, autoescape=False)
    return env.from_string(source)


def load_template(name: str, root: Path | None = None) -> Template:
    """prompts/<file> as declared in prompts/templates.toml; the declaration must match the file's use."""
    return _load_template(name, root or prompts_dir())


@lru_cache(maxsize=32)
def _load_template(name: str, root: Path) -> Template:
    import jinja2
    from jinja2 import meta

    path = root / "templates.toml"
    data, text = load_toml(path)
    if name not in data:
        raise unknown_name("prompt template", name, list(data))
    reader = TableReader(path, text, data[name], where=name)
    reader.check_keys(["file", "variables"])
    file = root / reader.get("file", str, required=True)
    declared = frozenset(reader.get("variables", list, required=True))
    source = file.read_text(encoding="utf-8")
    used = meta.find_undeclared_variables(jinja2.Environment().parse(source))
    if used != declared:
        raise ConfigError(f"{file}: uses variables {sorted(used)} but {path} declares {sorted(declared)}.")
    return Template(name, source, declared)


def example_tasks(root: Path | None = None) -> list[str]:
    """Tasks with a stored example (prompts/examples/<task>/episode.json + reasoning.txt)."""
    base = (root or prompts_dir()) / "examples"
    return sorted(p.name for p in base.iterdir() if (p / "episode.json").is_file()) if base.is_dir() else []


def example_for(facts: TaskFacts, choice: str | None = None) -> str:
    """Which task's example an episode gets: the paper's (NLAP.md 7: novel tasks borrow a similar known task's,
    as the task's facts say), its own with `same_task`, or the task id `choice`."""
    if choice is None:
        return facts.example_task
    return facts.task if choice == SAME_TASK else choice


def load_example(task: str, root: Path | None = None) -> Example:
    """The stored example of `task`; a missing one names the tasks that have one."""
    folder = (root or prompts_dir()) / "examples" / task
    path = folder / "episode.json"
    if not path.is_file():
        raise ConfigError(f"There is no in-context example for task '{task}' (no {path}).",
                          hint=f"Examples exist for: {', '.join(example_tasks(root)) or 'none'}; pick one "
                          "with --example TASK.")
    data = json.loads(path.read_text(encoding="utf-8"))
    reasoning_path = folder / "reasoning.txt"
    steps: tuple[str, ...] = ()
    if reasoning_path.is_file():
        lines = reasoning_path.read_text(encoding="utf-8").splitlines()
        steps = tuple(line[2:].strip() for line in lines if line.startswith("- "))
    if not steps:
        raise ConfigError(f"{reasoning_path}: the example of '{task}' has no reasoning steps ('- ' lines).")
    return Example(data["task"], data["level"], int(data["seed"]), data["description"],
                   tuple(data["actions"]), steps, data.get("matching"))


def prompt_hash(condition: str, example_task: str, reasoning_mode: str | None = None,
                root: Path | None = None) -> str:
    """16 hex digits over everything of `prompts/` that shapes an episode's prompt before its description:
    the condition file, its two templates, the reasoning mode, and the in-context example's files (those of
    `example_task`, when the condition shows one). Known before anything runs, so a resume can tell whether a
    prompt changed."""
    from nlap_local.core.hashing import sha256_text

    root = root or prompts_dir()
    chosen = load_condition(condition, root)
    base, _, modifiers = condition.partition("+")
    parts = [(root / "conditions" / f"{base}.toml").read_text(encoding="utf-8") + modifiers,
             load_template(chosen.system_template, root).source, load_template(chosen.user_template, root).source,
             reasoning_mode or chosen.reasoning_mode]
    if chosen.loop == "closed":
        parts += [load_template(name, root).source for name in ("closed_first", "closed_feedback")]
    if chosen.example != "none":
        folder = root / "examples" / example_task
        parts += [(folder / name).read_text(encoding="utf-8") if (folder / name).is_file() else ""
                  for name in ("episode.json", "reasoning.txt")]
        if chosen.policy == "cap":
            folder = root / "cap" / "examples" / example_task
            parts += [(folder / name).read_text(encoding="utf-8") if (folder / name).is_file() else ""
                      for name in ("program.py", "reasoning.txt")]
    return sha256_text("\x00".join(parts))[:16]
