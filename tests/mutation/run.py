"""`make mutation`: mutmut over the code whose mistakes would silently change results, one session per file."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
TARGETS = HERE / "targets.toml"
EQUIVALENT = HERE / "equivalent.toml"
OUT = Path(os.environ.get("NLAP_MUTATION_OUT", "runs/mutation"))  # the sessions, their logs and the report
# Copied beside each session's package copy: nlap_local.core.paths finds its data folders next to the package,
# and some tests read the docs there.
DATA = ("prompts", "fixtures", "configs", "models", "docs")
# mutmut's exit-code verdicts folded into the report's four; "not checked" is a mutant a stopped run left.
VERDICTS = {"killed": "killed", "caught by type check": "killed", "suspicious": "killed", "segfault": "killed",
            "timeout": "timed out", "survived": "survived", "no tests": "survived",
            "not checked": "not run", "check was interrupted by user": "not run", "skipped": "not run"}


@dataclass(frozen=True)
class Group:
    name: str
    title: str
    goal: float  # the share of mutants, after the equivalent list, that its tests must kill


@dataclass(frozen=True)
class Target:
    """One mutated file: its group, the test files that are run against its mutants, and (optionally) the
    only functions mutated ("Class.method" or "function"; empty: every function of the file)."""

    path: str
    group: str
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()
    deselect: tuple[str, ...] = ()  # node ids of those tests left out (see targets.toml for why)

    @property
    def slug(self) -> str:
        return self.path.removesuffix(".py").replace("/", ".")


@dataclass
class Mutant:
    name: str  # mutmut's, e.g. nlap_local.tasks.goals.x_in_workspace__mutmut_3: it shifts as code changes
    function: str
    key: str  # stable: the function and the changed lines, what equivalent.toml is keyed by
    verdict: str
    diff: str = ""


@dataclass
class FileResult:
    path: str
    group: str
    mutants: list[Mutant] = field(default_factory=list)
    seconds: float = 0.0
    error: str | None = None


def load_targets(path: Path = TARGETS) -> tuple[dict[str, Group], list[Target]]:
    data = tomllib.loads(path.read_text())
    groups = {name: Group(name, g["title"], float(g["goal"])) for name, g in data["groups"].items()}
    targets = [Target(t["path"], t["group"], tuple(t["tests"]), tuple(t.get("functions", ())),
                      tuple(t.get("deselect", ()))) for t in data["files"]]
    unknown = {t.group for t in targets} - set(groups)
    if unknown:
        raise ValueError(f"{path}: files name unknown groups {sorted(unknown)}")
    return groups, targets


def load_equivalent(path: Path = EQUIVALENT) -> dict[tuple[str, str], str]:
    """(file, stable mutant key) -> why no test can tell that mutant from the original."""
    entries = tomllib.loads(path.read_text()).get("equivalent", []) if path.exists() else []
    out: dict[tuple[str, str], str] = {}
    for entry in entries:
        if not entry.get("reason", "").strip():
            raise ValueError(f"{path}: the equivalent mutant {entry['mutant']!r} gives no reason")
        out[(entry["file"], entry["mutant"])] = entry["reason"]
    return out


def qualname(mutant_name: str) -> str:
    """`nlap_local.tasks.base.xǁTaskǁevaluate__mutmut_3` -> `Task.evaluate`; `...x_resolve__mutmut_1` -> `resolve`."""
    mangled = mutant_name.partition("__mutmut_")[0].rpartition(".")[2]
    if "ǁ" in mangled:
        _, cls, fn = mangled.split("ǁ")
        return f"{cls}.{fn}"
    return mangled.removeprefix("x_")


def stable_keys(function_diffs: Sequence[tuple[str, str]]) -> list[str]:
    """A key per (function, diff) that survives renumbering: the function and its changed lines, stripped;
    a second mutant with the same text in the same function (a repeated line) gets " #2"."""
    keys: list[str] = []
    seen: dict[str, int] = {}
    for function, diff in function_diffs:
        removed = [line[1:].strip() for line in diff.splitlines() if line.startswith("-") and not line.startswith("---")]
        added = [line[1:].strip() for line in diff.splitlines() if line.startswith("+") and not line.startswith("+++")]
        key = f"{function}: {' / '.join(removed)} -> {' / '.join(added)}"
        seen[key] = seen.get(key, 0) + 1
        keys.append(key if seen[key] == 1 else f"{key} #{seen[key]}")
    return keys


def in_scope(target: Target, mutant_name: str) -> bool:
    return not target.functions or qualname(mutant_name) in target.functions


def sample(names_by_file: dict[str, list[str]], count: int, seed: int, files: int | None = None
           ) -> dict[str, list[str]]:
    """`count` mutants drawn without replacement from `files` files drawn first (None: all files); the same
    for the same seed and mutants."""
    rng = random.Random(seed)
    paths = sorted(p for p, names in names_by_file.items() if names)
    paths = paths if files is None else sorted(rng.sample(paths, min(files, len(paths))))
    pool = [(path, name) for path in paths for name in sorted(names_by_file[path])]
    chosen = rng.sample(pool, min(count, len(pool)))
    out: dict[str, list[str]] = {}
    for path, name in sorted(chosen):
        out.setdefault(path, []).append(name)
    return out


# -- one file's mutmut session, in a fresh interpreter (mutmut keeps its configuration and state in globals)

def _configure(target: Target) -> None:
    from mutmut import configuration

    overlay = {"source_paths": ["nlap_local"], "only_mutate": [target.path], "also_copy": list(DATA),
               "pytest_add_cli_args": ["-p", "no:cacheprovider", "-m", "not network", "-W", "ignore"],
               "pytest_add_cli_args_test_selection": [*target.tests,
                                                      *(arg for test in target.deselect for arg in ("--deselect", test))],
               "mutants_dir": str(OUT / target.slug)}
    configuration._config_reader = lambda: lambda key, default: overlay.get(key, default)
    configuration.reset_config()


def _repair(folder: Path, target: Target) -> None:
    """A run killed while mutmut wrote a file's verdicts leaves them torn (mutmut reads that as none, silently):
    that file's mutants are generated and tested again."""
    meta = folder / (target.path + ".meta")
    try:
        json.loads(meta.read_text())
    except FileNotFoundError:
        return
    except ValueError:
        meta.unlink()
        (folder / target.path).unlink(missing_ok=True)


def _generate(jobs: int, target: Target) -> None:
    from mutmut import __main__ as mm
    from mutmut.mutation.trampoline import set_mutant_under_test

    set_mutant_under_test("mutant_generation")
    mm.config()
    os.makedirs(mm.get_mutants_dir(), exist_ok=True)
    _repair(Path(mm.get_mutants_dir()), target)
    mm.copy_src_dir()
    mm.copy_also_copy_files()
    mm.setup_source_paths()
    mm.store_lines_covered_by_tests()
    mm.create_mutants(jobs)


def _verdicts(target: Target) -> dict[str, str]:
    from mutmut.mutation.data import SourceFileMutationData
    from mutmut.stats import status_by_exit_code

    data = SourceFileMutationData(path=target.path)
    data.load()
    return {name: VERDICTS[status_by_exit_code[code]] for name, code in data.exit_code_by_key.items()
            if in_scope(target, name)}


def session(target: Target, jobs: int, only: Sequence[str] | None, list_only: bool) -> dict[str, object]:
    """Generate the file's mutants, run those without a verdict (or `only`), and return every verdict."""
    _configure(target)  # before mutmut.__main__, whose imports read the configuration
    from mutmut import __main__ as mm
    from mutmut.mutation.diff_apply import get_diff_for_mutant

    log = io.StringIO()
    with contextlib.redirect_stdout(log):
        _generate(jobs, target)
        if not list_only:  # mutmut's own bookkeeping: a changed test list or test file resets the verdicts it touches
            mm.collect_or_load_stats(mm.get_mutant_runner(jobs), mutants_caught_by_type_checker={},
                                     apply_config_invalidation=True)
    verdicts = _verdicts(target)
    if not verdicts:
        return {"mutants": [], "names": [], "error": f"no mutants of {', '.join(target.functions) or 'any function'}"}
    if list_only:
        return {"names": sorted(verdicts)}
    todo = list(only) if only is not None else [n for n, v in verdicts.items() if v == "not run"]
    error = None
    if todo:
        with contextlib.redirect_stdout(log):
            try:
                mm._run(todo, jobs)
            except SystemExit as exc:  # mutmut exits on a failing clean run or a broken test collection
                if exc.code:
                    error = f"mutmut stopped (exit {exc.code}):\n{log.getvalue()[-3000:]}"
        verdicts = _verdicts(target)
    names = sorted(verdicts, key=_order)
    diffs = [get_diff_for_mutant(n, path=target.path) for n in names]
    keys = stable_keys([(qualname(n), d) for n, d in zip(names, diffs, strict=True)])
    mutants = [Mutant(n, qualname(n), k, verdicts[n], d) for n, k, d in zip(names, keys, diffs, strict=True)]
    if only is not None:
        mutants = [m for m in mutants if m.name in set(only)]
    return {"mutants": [asdict(m) for m in mutants], "error": error}


def _saved(target: Target) -> Path:
    return ROOT / OUT / f"{target.slug}.result.json"


def _load(target: Target) -> FileResult:
    data = json.loads(_saved(target).read_text())
    return FileResult(data["path"], data["group"], [Mutant(**m) for m in data["mutants"]], data["seconds"], data["error"])


def _order(name: str) -> tuple[str, int]:
    head, _, number = name.rpartition("__mutmut_")
    return head, int(number)


def run_file(target: Target, jobs: int, only: Sequence[str] | None = None, list_only: bool = False) -> dict:
    """`session` in a child interpreter; its answer comes back as JSON on a file."""
    request = {"target": asdict(target), "jobs": jobs, "only": only, "list_only": list_only}
    answer = ROOT / OUT / f"{target.slug}.answer.json"
    answer.parent.mkdir(parents=True, exist_ok=True)
    answer.unlink(missing_ok=True)
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    log = answer.with_suffix("").with_suffix(".log")
    with log.open("w") as out:
        done = subprocess.run([sys.executable, "-m", "tests.mutation.run", "--session", json.dumps(request),
                               "--answer", str(answer)], cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                              check=False)
    if done.returncode != 0 or not answer.exists():
        return {"mutants": [], "names": [], "error": f"the session exited {done.returncode}: see {log}"}
    return json.loads(answer.read_text())


# -- the report

def score(counts: dict[str, int]) -> float | None:
    """Killed and timed-out mutants over all that ran, the equivalent ones left out; None if none ran."""
    real = counts["killed"] + counts["timed out"] + counts["survived"]
    return None if real == 0 else (counts["killed"] + counts["timed out"]) / real


def tally(mutants: Iterable[Mutant]) -> dict[str, int]:
    counts = {"killed": 0, "timed out": 0, "survived": 0, "equivalent": 0, "not run": 0}
    for m in mutants:
        counts[m.verdict] += 1
    return counts


def apply_equivalent(results: Sequence[FileResult], equivalent: dict[tuple[str, str], str]) -> list[tuple[str, str]]:
    """Mark surviving mutants on the list as equivalent; return the list's entries that matched no survivor
    (stale: the code changed, or a test now kills it) of the files that ran completely."""
    used: set[tuple[str, str]] = set()
    for result in results:
        for m in result.mutants:
            if (result.path, m.key) in equivalent:
                used.add((result.path, m.key))
                if m.verdict == "survived":
                    m.verdict = "equivalent"
    ran = {r.path for r in results if r.mutants and not any(m.verdict == "not run" for m in r.mutants)}
    return sorted(k for k in equivalent if k[0] in ran and (k not in used or _killed(results, k)))


def _killed(results: Sequence[FileResult], key: tuple[str, str]) -> bool:
    return any(r.path == key[0] and m.key == key[1] and m.verdict in ("killed", "timed out")
               for r in results for m in r.mutants)


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f} %"


def report(groups: dict[str, Group], results: Sequence[FileResult], stale: Sequence[tuple[str, str]],
           command: str, seconds: float) -> tuple[str, dict[str, object]]:
    """The markdown and JSON report: per file and group, killed / timed out / survived / equivalent and the score."""
    files = []
    for r in results:
        counts = tally(r.mutants)
        files.append({"path": r.path, "group": r.group, **counts, "score": score(counts), "seconds": round(r.seconds, 1),
                      "error": r.error, "survivors": [{"key": m.key, "name": m.name, "diff": m.diff}
                                                      for m in r.mutants if m.verdict == "survived"]})
    group_rows = []
    for name, group in groups.items():
        counts = tally(m for r in results if r.group == name for m in r.mutants)
        group_rows.append({"group": name, "title": group.title, "goal": group.goal, **counts, "score": score(counts)})
    overall = tally(m for r in results for m in r.mutants)
    data: dict[str, object] = {"command": command, "seconds": round(seconds, 1), "groups": group_rows, "files": files,
                               "overall": {**overall, "score": score(overall)},
                               "stale_equivalent": [list(k) for k in stale]}
    head = "| {} | killed | timed out | survived | equivalent | not run | score |"
    lines = ["# Mutation testing", "", f"`{command}` ({seconds / 60:.1f} min)", "", head.format("group") + " goal |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for g in group_rows:
        lines.append(f"| {g['title']} | {g['killed']} | {g['timed out']} | {g['survived']} | {g['equivalent']} | "
                     f"{g['not run']} | {_percent(g['score'])} | {_percent(g['goal'])} |")
    lines.append(f"| **overall** | {overall['killed']} | {overall['timed out']} | {overall['survived']} | "
                 f"{overall['equivalent']} | {overall['not run']} | {_percent(score(overall))} | |")
    lines += ["", head.format("file"), "|---|---:|---:|---:|---:|---:|---:|"]
    for f in files:
        lines.append(f"| `{f['path']}` | {f['killed']} | {f['timed out']} | {f['survived']} | {f['equivalent']} | "
                     f"{f['not run']} | {_percent(f['score'])} |")  # type: ignore[arg-type]
    for f in files:
        if f["error"]:
            lines += ["", f"## `{f['path']}`: the run failed", "", "```", str(f["error"]), "```"]
        if f["survivors"]:
            lines += ["", f"## Survivors in `{f['path']}`", ""]
            lines += [f"* `{s['key']}` ({s['name']})" for s in f["survivors"]]  # type: ignore[union-attr]
    if stale:
        lines += ["", "## Stale equivalent entries (no surviving mutant has their key)", ""]
        lines += [f"* `{path}`: `{key}`" for path, key in stale]
    return "\n".join(lines) + "\n", data


def benchmarks_section(data: dict[str, object]) -> str:
    """The BENCHMARKS.md section (`nlap bench all` keeps sections it did not write): the scores per group and
    file, the time on this machine, when and at which revision."""
    rows = ["| group | mutants | killed | timed out | survived | equivalent | score | goal |",
            "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for g in data["groups"]:  # type: ignore[attr-defined]
        total = sum(g[k] for k in ("killed", "timed out", "survived", "equivalent", "not run"))
        rows.append(f"| {g['title']} | {total} | {g['killed']} | {g['timed out']} | {g['survived']} | "
                    f"{g['equivalent']} | {_percent(g['score'])} | {_percent(g['goal'])} |")
    rows += ["", "| file | killed | timed out | survived | equivalent | not run | score |", "|---|---:|---:|---:|---:|---:|---:|"]
    rows += [f"| `{f['path']}` | {f['killed']} | {f['timed out']} | {f['survived']} | {f['equivalent']} | "
             f"{f['not run']} | {_percent(f['score'])} |" for f in data["files"]]  # type: ignore[attr-defined]
    seconds = sum(f["seconds"] for f in data["files"])  # type: ignore[attr-defined]
    revision = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=False).stdout.strip() or "unknown"
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return ("## `make mutation`\n\nThe mutation score (mutmut; killed and timed-out mutants over all but the "
            "equivalent ones, [docs/testing.md](docs/testing.md)), each file's latest full run on this machine, "
            f"{os.cpu_count()} cores.\n\n" + "\n".join(rows) +
            f"\n\n_{seconds:.0f} s in the latest run of each file (a resumed run tests only what changed); "
            f"{when}, {revision}._\n")


def write_section(path: Path, section: str) -> None:
    """Replace this run's section of a BENCHMARKS.md (or add it at the end), leaving the others as they are."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    head = section.split("\n", 1)[0]
    start = text.find(head + "\n")
    if start < 0:
        text = text.rstrip("\n") + "\n\n" + section
    else:
        end = text.find("\n## `", start + len(head))
        text = text[:start] + section + ("\n" + text[end + 1:] if end >= 0 else "")
    path.write_text(text)


def failed_goals(data: dict[str, object], groups: dict[str, Group]) -> list[str]:
    return [f"{g['title']}: {_percent(g['score'])} killed, under the goal of {_percent(g['goal'])}"
            for g in data["groups"] if g["score"] is not None and g["score"] < groups[g["group"]].goal]  # type: ignore[union-attr]


def parser() -> argparse.ArgumentParser:
    """The command line of `make mutation` and of CI's sample."""
    cli = argparse.ArgumentParser(description=__doc__)
    cli.add_argument("files", nargs="*", help="only these files of targets.toml (default: all); resumes")
    cli.add_argument("--group", action="append", default=[], help="only the files of this group")
    cli.add_argument("--jobs", type=int, default=2, help="mutants tested at once")
    cli.add_argument("--sample", type=int, help="CI: run this many mutants drawn with --seed, anew each time, "
                                                   "and fail on a survivor that is not on the equivalent list")
    cli.add_argument("--files", type=int, dest="sample_files", help="with --sample: draw the mutants from this many files, drawn first "
                                                  "(each file's session first runs its tests once)")
    cli.add_argument("--seed", type=int, default=0)
    cli.add_argument("--report-only", action="store_true", help="write the report from the saved results "
                                                                 "without running anything")
    cli.add_argument("--benchmarks", type=Path, help="also write the scores as a section of this markdown file "
                                                        "(BENCHMARKS.md)")
    cli.add_argument("--targets", type=Path, default=TARGETS, help="the file list (default: %(default)s)")
    cli.add_argument("--session", help=argparse.SUPPRESS)
    cli.add_argument("--answer", help=argparse.SUPPRESS)
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    cli = parser()
    args = cli.parse_args(argv)
    if args.session:
        request = json.loads(args.session)
        answer = session(Target(**{k: tuple(v) if isinstance(v, list) else v for k, v in request["target"].items()}),
                         request["jobs"], request["only"], request["list_only"])
        Path(args.answer).write_text(json.dumps(answer))
        return 0

    groups, targets = load_targets(args.targets)
    chosen = [t for t in targets if (not args.files or t.path in args.files) and
              (not args.group or t.group in args.group)]
    missing = set(args.files) - {t.path for t in targets}
    if missing:
        cli.error(f"not in {args.targets}: {', '.join(sorted(missing))}")
    command = " ".join(["python -m tests.mutation.run", *(argv if argv is not None else sys.argv[1:])])
    start = time.monotonic()
    only: dict[str, list[str]] | None = None
    if args.sample is not None:
        names = {t.path: run_file(t, args.jobs, list_only=True).get("names", []) for t in chosen}
        only = sample(names, args.sample, args.seed, args.sample_files)
        print(f"mutation: {args.sample} mutants of {len(only)} files, seed {args.seed}", flush=True)
        chosen = [t for t in chosen if t.path in only]
    results = []
    for target in [] if args.report_only else chosen:
        began = time.monotonic()
        print(f"mutation: {target.path}", flush=True)
        answer = run_file(target, args.jobs, only[target.path] if only is not None else None)
        result = FileResult(target.path, target.group, [Mutant(**m) for m in answer.get("mutants", [])],
                            time.monotonic() - began, answer.get("error"))
        results.append(result)
        if only is None:
            _saved(target).write_text(json.dumps(asdict(result)))
    if only is None:  # the report covers every file's latest full run, also those not run this time
        results = [_load(t) for t in targets if _saved(t).exists()]
    stale = apply_equivalent(results, load_equivalent())
    markdown, data = report(groups, results, stale if only is None else [], command, time.monotonic() - start)
    name = "sample" if only is not None else "report"
    (ROOT / OUT).mkdir(parents=True, exist_ok=True)
    (ROOT / OUT / f"{name}.md").write_text(markdown)
    (ROOT / OUT / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")
    print(markdown)
    if args.benchmarks and only is None:
        write_section(args.benchmarks, benchmarks_section(data))
    errors = [f"{r.path}: {r.error.splitlines()[0]}" for r in results if r.error]
    survivors = [f"{r.path}: {m.key}" for r in results for m in r.mutants if m.verdict == "survived"]
    if only is not None:
        problems = errors + [f"a mutant survived that is not on {EQUIVALENT.name}: {s}" for s in survivors]
    else:
        problems = errors + failed_goals(data, groups)
    for problem in problems:
        print(f"mutation: {problem}", file=sys.stderr)
    print(f"mutation: wrote {OUT / name}.md and .json ({(time.monotonic() - start) / 60:.1f} min)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
