"""Sweep configuration: benches x tasks x levels x seeds x models x conditions x describers, from TOML or flags."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from nlap_local.backends.options import SPECULATE_MOST
from nlap_local.core.errors import ConfigError, NlapError, UnknownNameError
from nlap_local.core.registry import unknown_name
from nlap_local.core.tomlfile import TableReader, line_of_value, load_toml
from nlap_local.eval.benches import KIT
from nlap_local.eval.paper import PAPER_TASKS

# Baselines are chosen like models. oracle: the task's privileged oracle on the simulator (no text);
# random: uniformly random schema-valid plans through the planner path; perfect-text: the oracle's plan
# written as model text through the planner path (the ceiling of the text interface).
ORACLE, RANDOM, PERFECT = "oracle", "random", "perfect-text"
BASELINES = (ORACLE, RANDOM, PERFECT)
BASELINE_ALIASES = {"perfect_text": PERFECT, "perfect": PERFECT, "rand": RANDOM}
NO_CONDITION = "-"  # baselines ignore the prompt condition; one cell per episode
TASK_SETS = ("paper", "all")
LEVEL_CHOICES = ("paper", "all", "L1", "L2", "L3", "L4")
SWEEP_KEYS = ("name", "bench", "tasks", "levels", "episodes", "first_seed", "models", "conditions", "describers",
              "backend", "decoding", "max_tokens", "parallel", "batch_invariant", "speculate", "n_ctx", "workers", "transcripts",
              "gifs", "executor", "address")
N_CTX_RANGE = (256, 131072)  # a context window in tokens; a model's own window caps it when it loads
EXECUTORS = ("local", "ray")  # where model episodes run: this process, or a Ray cluster (eval.ray_executor)


@dataclass(frozen=True)
class SweepConfig:
    """One sweep. `levels` "paper" runs each task at its first level (L1 for the paper's placement
    tasks, L4 for its novel tasks); "all" at every level it exists at; else the listed levels
    (a task missing from a level is skipped there). Seeds are first_seed .. first_seed + episodes - 1.
    `describers` are labels (a name, or a name with the options that differ from its defaults:
    "noisy:p_shape=0.2"); `benches` name the episode sources (eval.benches), the kit's own by default."""

    tasks: tuple[str, ...] = PAPER_TASKS
    levels: tuple[str, ...] = ("paper",)
    episodes: int = 3
    first_seed: int = 0
    models: tuple[str, ...] = ("smollm2-135m-instruct-q4_1",)
    conditions: tuple[str, ...] = ("cot", "no_cot")
    describers: tuple[str, ...] = ("ground_truth",)
    benches: tuple[str, ...] = (KIT,)
    backend: str | None = None
    # decoding overrides; None keeps each model's catalog [decoding] (eval.decoding.merge)
    max_tokens: int | None = None
    temperature: float | None = None
    top_p: float | None = None
    top_k: int | None = None
    sampling_seed: int | None = None
    parallel: int = 1  # model episodes in flight: their LLM calls decoded together (llama.cpp) or concurrent (HTTP)
    # llama.cpp: decode in fixed-shape steps, so a record's text is the same at any `parallel` and beside any
    # other episodes (docs/backends.md, "Batch-invariant decoding")
    batch_invariant: bool = False
    # llama.cpp: up to this many guessed tokens a decode step, looked up in the episode's own prompt and output,
    # kept where the model picks them; batch-invariant, the records are the same as without it
    speculate: int = 0
    n_ctx: int | None = None  # a local backend's context window per sequence (None: what the conditions need)
    workers: int = 2  # processes for the baselines (measured: 2 halve their time on 2 cores); models use one
    transcripts: bool = True  # one JSON transcript per model episode (prompt, output, steps)
    gifs: bool = False  # top-view GIFs for the transcripts (costs a render per action)
    executor: str = "local"  # one of EXECUTORS; never changes a record but for its provenance
    address: str | None = None  # the Ray cluster (executor "ray"): None starts one here, "auto" finds `ray start`'s
    name: str = "sweep"
    source: str = field(default="flags", compare=False)

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.episodes)

    @property
    def decoding(self) -> dict[str, Any]:
        """The sweep's decoding overrides, by their names in a [decoding] table (None: not set)."""
        return {"temperature": self.temperature, "top_p": self.top_p, "top_k": self.top_k,
                "max_tokens": self.max_tokens, "seed": self.sampling_seed}

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "tasks": list(self.tasks), "levels": list(self.levels), "episodes": self.episodes,
                "first_seed": self.first_seed, "models": list(self.models), "conditions": list(self.conditions),
                "describers": list(self.describers), "backend": self.backend, "max_tokens": self.max_tokens,
                "temperature": self.temperature, "top_p": self.top_p, "top_k": self.top_k,
                "sampling_seed": self.sampling_seed, "parallel": self.parallel, "workers": self.workers,
                "transcripts": self.transcripts,
                "gifs": self.gifs, "executor": self.executor, "address": self.address,
                # only when set: a flags-only sweep's folder is named by this dict's hash, and older ones resume
                **({"n_ctx": self.n_ctx} if self.n_ctx is not None else {}),
                **({"batch_invariant": True} if self.batch_invariant else {}),
                **({"speculate": self.speculate} if self.speculate else {}),
                **({"benches": list(self.benches)} if self.benches != (KIT,) else {})}


@dataclass(frozen=True)
class Cell:
    """One episode of a sweep; its key fields are the store's CELL_FIELDS."""

    task: str
    level: str
    seed: int
    model: str
    condition: str
    describer: str  # a label: "ground_truth", "noisy:p_shape=0.2"
    bench: str = KIT

    @property
    def key(self) -> tuple[str, ...]:
        return (self.task, self.level, str(self.seed), self.model, self.condition, self.describer, self.bench)

    @property
    def is_baseline(self) -> bool:
        return self.model in BASELINES


def canonical_model(name: str) -> str:
    """A baseline's id (with its aliases), a catalog model id, or a model reference (a .gguf file, a Hugging
    Face folder, a server model; backends.modelref) in its canonical spelling, checked to resolve; unknown
    names suggest the closest."""
    name = BASELINE_ALIASES.get(name, name)
    if name in BASELINES:
        return name
    from nlap_local.backends.catalog import load_catalog
    from nlap_local.backends.modelref import SPELLINGS, parse_reference, resolve_model

    catalog = load_catalog()
    if parse_reference(name, catalog).kind == "catalog" and name not in catalog:
        error = unknown_name("model", name, [*catalog, *BASELINES])
        error.hint = f"{error.hint + ' ' if error.hint else ''}A model is named by {SPELLINGS}."
        raise error
    return resolve_model(name).ref


def resolve_tasks(names: Iterable[str]) -> tuple[str, ...]:
    """Task sets ("paper", "all") and task names (ids, numbers, aliases) -> task ids, in order, no repeats."""
    from nlap_local.tasks import TASK_IDS, canonical

    out: list[str] = []
    for name in names:
        expanded = PAPER_TASKS if name == "paper" else TASK_IDS if name == "all" else (canonical(name),)
        out.extend(t for t in expanded if t not in out)
    if not out:
        raise ConfigError("A sweep needs at least one task.")
    return tuple(out)


def task_levels(task: str, levels: Sequence[str], bench: str = KIT) -> list[str]:
    """The levels `task` runs at in a sweep asking for `levels`, on `bench`."""
    from nlap_local.eval.benches import get_bench

    have = list(get_bench(bench).levels(task))
    out: list[str] = []
    for level in levels:
        chosen = have[:1] if level == "paper" else have if level == "all" else [level] if level in have else []
        out.extend(lv for lv in chosen if lv not in out)
    return out


def validate(config: SweepConfig) -> SweepConfig:
    """Check names and numbers; returns the config with canonical task and model ids."""
    from nlap_local.eval.benches import BENCHES
    from nlap_local.perception import describer_spec
    from nlap_local.policy.prompts import condition_names, load_condition

    if config.episodes < 1:
        raise ConfigError(f"episodes must be at least 1, not {config.episodes}.")
    if config.workers < 1:
        raise ConfigError(f"workers must be at least 1, not {config.workers}.")
    if not 1 <= config.parallel <= 64:
        raise ConfigError(f"parallel must be 1 .. 64, not {config.parallel}.")
    if not 0 <= config.speculate <= SPECULATE_MOST:
        raise ConfigError(f"speculate must be 0 .. {SPECULATE_MOST}, not {config.speculate}.")
    if config.n_ctx is not None and not N_CTX_RANGE[0] <= config.n_ctx <= N_CTX_RANGE[1]:
        raise ConfigError(f"n_ctx must be {N_CTX_RANGE[0]} .. {N_CTX_RANGE[1]}, not {config.n_ctx}.")
    if config.executor not in EXECUTORS:
        raise unknown_name("executor", config.executor, EXECUTORS)
    if config.address is not None and config.executor != "ray":
        raise ConfigError(f"address {config.address!r} is for the Ray executor; this sweep's executor is "
                          f"{config.executor!r}.", hint="Add --executor ray (executor = \"ray\"), or drop the address.")
    from nlap_local.eval.decoding import check_override

    for name, value in config.decoding.items():
        if value is not None:
            check_override(name, value)
    for level in config.levels:
        if level not in LEVEL_CHOICES:
            raise unknown_name("level", level, LEVEL_CHOICES)
    for condition in config.conditions:
        if condition not in condition_names():
            load_condition(condition)  # raises with suggestions
    describers = tuple(dict.fromkeys(describer_spec(d).label for d in config.describers))
    benches = tuple(dict.fromkeys(BENCHES.canonical(b) for b in config.benches))
    if not config.models or not config.conditions or not config.describers or not config.benches:
        raise ConfigError("A sweep needs at least one model, one condition, one describer and one bench.")
    models = tuple(dict.fromkeys(canonical_model(m) for m in config.models))
    return replace(config, tasks=resolve_tasks(config.tasks), models=models, describers=describers,
                   benches=benches)


def cells(config: SweepConfig) -> list[Cell]:
    """Every episode of the sweep, in run order.

    Per model, prompts that share the longest prefix run back to back, so llama.cpp keeps that prefix's
    KV state: tasks that show the same in-context example form a group; in a group, conditions (the
    system prompt and the example's description are shared, its answer differs), then tasks, levels,
    describers, benches and seeds. Over a sweep this evaluates as few prompt tokens as any prefix cache could
    (`nlap bench reuse` measures it). Baselines run once per episode, not per condition; the oracle, which
    reads no description, once per bench.
    """
    from nlap_local.eval.benches import get_bench

    out: list[Cell] = []
    for model in config.models:
        if model in BASELINES:
            describers = [config.describers[0]] if model == ORACLE else list(config.describers)
            out.extend(Cell(task, level, seed, model, NO_CONDITION, describer, bench)
                       for describer in describers for bench in config.benches for task in config.tasks
                       for level in task_levels(task, config.levels, bench) for seed in config.seeds)
            continue
        groups: dict[str, list[str]] = {}
        for task in config.tasks:
            groups.setdefault(get_bench(config.benches[0]).facts(task).example_task, []).append(task)
        for tasks in groups.values():
            for condition in config.conditions:
                for task in tasks:
                    have = {bench: task_levels(task, config.levels, bench) for bench in config.benches}
                    for level in dict.fromkeys(lv for levels in have.values() for lv in levels):
                        out.extend(Cell(task, level, seed, model, condition, describer, bench)
                                   for describer in config.describers for bench in config.benches
                                   if level in have[bench] for seed in config.seeds)
    return out


def load_sweep(path: Path) -> SweepConfig:
    """Read a sweep TOML file; unknown keys, wrong types and unknown names are errors naming file and line."""
    data, text = load_toml(path)
    reader = TableReader(path, text, data)
    reader.check_keys(SWEEP_KEYS)
    base = SweepConfig()

    def names(key: str, default: tuple[str, ...]) -> tuple[str, ...]:
        value = reader.get(key, (str, list), list(default))
        values = [value] if isinstance(value, str) else value
        if not all(isinstance(v, str) for v in values):
            raise reader.fail(key, "must be a string or a list of strings")
        return tuple(values)

    def describers() -> tuple[str, ...]:
        """Names or labels, or tables with a `name` and the describer's options: {name = "noisy", p_shape = 0.2}."""
        from nlap_local.perception import describer_spec

        value = reader.get("describers", (str, list), list(base.describers))
        out = []
        for item in [value] if isinstance(value, str) else value:
            if isinstance(item, dict):
                options = dict(item)
                name = options.pop("name", None)
                if not isinstance(name, str):
                    raise reader.fail("describers", "a describer table needs its name: {name = \"noisy\", ...}")
                out.append(describer_spec(name, options).label)
            elif isinstance(item, str):
                out.append(item)
            else:
                raise reader.fail("describers", "must be names, labels or tables {name = ..., option = value}")
        return tuple(out)

    def count(key: str, default: int, least: int) -> int:
        value: int = reader.get(key, int, default)
        if value < least:
            raise reader.fail(key, f"must be at least {least}, not {value}")
        return value

    try:
        config = SweepConfig(
            tasks=names("tasks", ("paper",)), levels=names("levels", base.levels),
            episodes=count("episodes", base.episodes, 1), first_seed=count("first_seed", 0, 0),
            models=names("models", base.models), conditions=names("conditions", base.conditions),
            describers=describers(), benches=names("bench", base.benches), backend=reader.get("backend", str, None),
            workers=count("workers", base.workers, 1), parallel=count("parallel", base.parallel, 1),
            n_ctx=reader.get("n_ctx", int, None), batch_invariant=reader.get("batch_invariant", bool, False),
            speculate=count("speculate", 0, 0),
            transcripts=reader.get("transcripts", bool, True),
            gifs=reader.get("gifs", bool, False), executor=reader.get("executor", str, "local"),
            address=reader.get("address", str, None), name=reader.get("name", str, path.stem), source=str(path),
            **_decoding_table(reader))
        return validate(config)
    except NlapError as exc:  # unknown names, bad counts: say which file (and line) they came from
        if str(path) in exc.message:
            raise
        line = line_of_value(text, exc.name) if isinstance(exc, UnknownNameError) and exc.name else None
        exc.message = f"{path}:{line}: {exc.message}" if line else f"{path}: {exc.message}"
        raise


def _decoding_table(reader: TableReader) -> dict[str, Any]:
    """A sweep's [decoding] table (temperature, top_p, top_k, max_tokens, seed) as SweepConfig fields; a
    top-level `max_tokens` is the same as [decoding] max_tokens."""
    from nlap_local.eval.decoding import FIELDS, override_problem

    table = reader.sub("decoding", reader.get("decoding", dict, {}))
    table.check_keys(FIELDS)
    values = {name: table.data[name] for name in FIELDS if name in table.data}
    if "max_tokens" in reader.data:
        if "max_tokens" in values:
            raise reader.fail("max_tokens", "is given twice: at the top and in [decoding]; keep one")
        values["max_tokens"] = reader.data["max_tokens"]
    for name, value in values.items():
        problem = override_problem(name, value)
        if problem:
            raise (table if name in table.data else reader).fail(name, problem)
    return {"temperature": values.get("temperature"), "top_p": values.get("top_p"), "top_k": values.get("top_k"),
            "max_tokens": values.get("max_tokens"), "sampling_seed": values.get("seed")}
