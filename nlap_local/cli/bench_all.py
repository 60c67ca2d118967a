"""`nlap bench all`: every benchmark in turn, one process each, written to BENCHMARKS.md with the machine."""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import click

from nlap_local.core.progress import note

SECOND_MODEL = "qwen2.5-coder-0.5b-instruct-q4_k_m"
# (benchmark, arguments) in run order; `make bench` runs them all.
PLAN: list[tuple[str, list[str]]] = [
    ("sim", []),
    ("backends", []),
    ("episode", []),
    ("episode", ["--model", SECOND_MODEL, "--episodes", "4", "--repeats", "2"]),
    ("episode", ["--no-fast-forward", "--episodes", "4", "--repeats", "2"]),
    ("throughput", ["--parallel", "1,8", "--save", "runs/bench-throughput"]),  # ~40 min; saved results are reused
    ("reuse", []),
    ("stages", []),
    ("fuzz", []),
    ("describers", []),  # ~1 min; needs torch (the dev environment has it)
]


@click.command("all")
@click.option("--only", multiple=True, help="Run only these benchmarks (repeatable): sim, backends, episode, throughput, reuse, "
                                         "stages, fuzz, describers.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=Path("BENCHMARKS.md"),
              show_default=True, help="The markdown file to write (rewritten after each benchmark).")
def bench_all(only: tuple[str, ...], out: Path) -> None:
    """Run the benchmarks one after another, each as `nlap bench NAME ...` in its own process, and write
    their tables, the exact commands and the machine (nproc, CPU model, versions) to one markdown file.
    Run it alone on the machine: anything else running skews every number."""
    names = {name for name, _ in PLAN}
    unknown = sorted(set(only) - names)
    if unknown:
        raise click.BadParameter(f"unknown benchmark {', '.join(unknown)}; choose from {', '.join(sorted(names))}",
                                 param_hint="--only")
    plan = [(name, args) for name, args in PLAN if not only or name in only]
    kept = _kept(out, only)
    sections: dict[str, str] = {}
    failed = 0
    for i, (name, args) in enumerate(plan, start=1):
        command = ["nlap", "bench", name, *args]
        note(f"bench all: [{i}/{len(plan)}] {shlex.join(command)}")
        clock = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "nlap_local", "bench", name, *args], stdout=subprocess.PIPE,
                              text=True, env={**os.environ, "NLAP_TABLE_FORMAT": "markdown"}, check=False)
        seconds = time.perf_counter() - clock
        body = done.stdout.strip() if done.returncode == 0 else (
            f"Failed with exit code {done.returncode}; its messages are on the terminal that ran it.\n\n"
            + done.stdout.strip())
        failed += done.returncode != 0
        machine = _machine()
        sections[shlex.join(command)] = (f"## `{shlex.join(command)}`\n\n{body}\n\n"
                                         f"_{seconds:.0f} s; {machine['date']}, {machine['nlap-local']}._\n")
        out.write_text(_document(_in_plan_order({**kept, **sections})), encoding="utf-8")
    note(f"bench all: wrote {out} ({len(plan) - failed} of {len(plan)} benchmarks succeeded)")
    if failed:
        raise SystemExit(1)


def _kept(path: Path, only: tuple[str, ...]) -> dict[str, str]:
    """The sections of an earlier file a run keeps: with --only, every one (its own are replaced as they are
    measured); without, those other commands wrote (`make mutation`), since every benchmark is rewritten."""
    found = _sections(path) if path.is_file() else {}
    return found if only else {command: text for command, text in found.items() if not command.startswith("nlap bench ")}


def _sections(path: Path) -> dict[str, str]:
    """The benchmark sections of an earlier file, by command (an `--only` run replaces just its own)."""
    found: dict[str, str] = {}
    for chunk in path.read_text(encoding="utf-8").split("\n## `")[1:]:
        command = chunk.split("`", 1)[0]
        found[command] = "## `" + chunk.rstrip("\n") + "\n"
    return found


def _in_plan_order(sections: dict[str, str]) -> list[str]:
    order = [shlex.join(["nlap", "bench", name, *args]) for name, args in PLAN]
    return [sections[c] for c in sorted(sections, key=lambda c: order.index(c) if c in order else len(order))]


def _document(sections: list[str]) -> str:
    header = ["# Benchmarks", "",
              "Written by `make bench` (`nlap bench all`); every number is measured on the machine below, with",
              "nothing else running. Re-run any section with its command. Timings on shared machines are noisy:",
              "each benchmark reports medians over repetitions.", "", "| machine | |", "|---|---|"]
    header += [f"| {key} | {value} |" for key, value in _machine().items()]
    header += ["", "Each section ends with the seconds it took, when it ran and on which revision; `nlap bench all",
               "--only NAME` reruns one benchmark and keeps the other sections (the machine table is rewritten).", ""]
    return "\n".join(header) + "\n" + "\n".join(sections)


def _machine() -> dict[str, str]:
    from nlap_local import __version__
    from nlap_local.core.packages import package_versions
    from nlap_local.eval.runner import provenance

    revision = provenance()["git_revision"]
    revision = revision[:12] + ("-dirty" if revision.endswith("-dirty") else "")
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        memory = f"{os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES') / 2**30:.1f} GiB"
    except (ValueError, OSError):
        memory = "unknown"
    versions = [f"{name} {version}" for name, version in package_versions().items()]
    return {"date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"), "nproc": str(os.cpu_count()),
            "usable cores": str(len(os.sched_getaffinity(0))) if hasattr(os, "sched_getaffinity") else "?",
            "CPU": cpu, "memory": memory, "OS": platform.platform(), "Python": platform.python_version(),
            "nlap-local": f"{__version__} ({revision})", "packages": ", ".join(versions)}
