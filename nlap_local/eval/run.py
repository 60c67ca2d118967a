"""Running a sweep: skip finished cells, run the rest (baselines in parallel workers), append each record."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.core.errors import NlapError
from nlap_local.eval.progress import SweepBar, Tally
from nlap_local.eval.store import RecordStore, cell_key
from nlap_local.eval.sweep import BASELINES, Cell, SweepConfig, cells

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend

RECORDS = "records.jsonl"
SWEEP_FILE = "sweep.json"


class SweepInterrupted(NlapError):
    """Ctrl-C during a sweep: what is done is kept; the same command resumes."""

    exit_code = 130


@dataclass(frozen=True)
class SweepResult:
    """What one invocation did."""

    run_dir: Path
    total: int
    skipped: int  # finished before this invocation
    ran: int
    torn_tail_bytes: int
    seconds: float


def store_for(run_dir: Path) -> RecordStore:
    return RecordStore(run_dir / RECORDS)


def load_run_config(run_dir: Path) -> SweepConfig:
    """The sweep a run folder was started with (for `nlap eval --resume RUN`)."""
    from nlap_local.eval.sweep import validate

    path = run_dir / SWEEP_FILE
    if not path.is_file():
        raise NlapError(f"{run_dir} is not a sweep run folder (it has no {SWEEP_FILE}).")
    data = json.loads(path.read_text(encoding="utf-8"))
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    return validate(SweepConfig(**fields, source=str(path)))


def _write_config(run_dir: Path, config: SweepConfig) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / SWEEP_FILE
    text = json.dumps(config.to_dict(), indent=2) + "\n"
    if path.is_file() and path.read_text(encoding="utf-8") != text:
        # a changed sweep in the same folder: keep the earlier config beside it, records stay valid per cell
        previous = run_dir / "sweep.previous.json"
        previous.write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
    path.write_text(text, encoding="utf-8")


def run_sweep(config: SweepConfig, run_dir: Path, *, progress: bool = True,
              on_record: Callable[[Mapping[str, Any]], None] | None = None,
              factory: Callable[[str], Backend] | None = None) -> SweepResult:
    """Run every cell of `config` that `run_dir` has no record of; records are appended as each finishes."""
    import time

    _write_config(run_dir, config)
    store = store_for(run_dir)
    loaded = store.load()
    done = {cell_key(r) for r in loaded.records}
    todo = [c for c in cells(config) if c.key not in done]
    total = len(cells(config))
    kinds = {"baseline": sum(c.is_baseline for c in todo), "model": sum(not c.is_baseline for c in todo)}
    tally = Tally(total, total - len(todo), kinds)
    clock = time.perf_counter()
    with SweepBar(tally, enabled=progress) as bar:
        if loaded.torn_tail_bytes:
            bar.note(f"eval: cut a torn last record ({loaded.torn_tail_bytes} bytes); that episode runs again")
        if tally.done:
            bar.note(f"eval: resuming {run_dir}: {tally.done} of {total} episodes already done")
        try:
            for record in _records(config, run_dir, todo, factory):
                store.append(record)
                bar.update(record, "baseline" if record["model"] in BASELINES else "model")
                if on_record:
                    on_record(record)
        except KeyboardInterrupt:
            raise SweepInterrupted(
                f"Stopped after {tally.done} of {total} episodes; every finished episode is saved in "
                f"{store.path}.", hint="Run the same command again (or `nlap eval --resume "
                f"{run_dir}`) to resume where it stopped.") from None
    return SweepResult(run_dir, total, total - len(todo), tally.finished, loaded.torn_tail_bytes,
                       time.perf_counter() - clock)


def _records(config: SweepConfig, run_dir: Path, todo: list[Cell],
             factory: Callable[[str], Backend] | None) -> Iterator[dict[str, Any]]:
    """Baselines first (in `config.workers` processes when > 1), then model cells in one process, in order."""
    from nlap_local.eval.runner import PlannerCells

    baselines = [c for c in todo if c.is_baseline]
    models = [c for c in todo if not c.is_baseline]
    if baselines and config.workers > 1:
        yield from _parallel(config, run_dir, baselines)
    else:
        models = baselines + models
    runner = PlannerCells(config, run_dir, factory)
    try:
        for cell in models:
            yield runner.run(cell)
    finally:
        runner.close()


def _parallel(config: SweepConfig, run_dir: Path, todo: list[Cell]) -> Iterator[dict[str, Any]]:
    """Baseline cells over a process pool; records come back in completion order (the parent appends)."""
    import functools
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    from nlap_local.eval.runner import run_baseline_cell

    work = functools.partial(run_baseline_cell, config, str(run_dir))
    context = multiprocessing.get_context("forkserver")
    pool = ProcessPoolExecutor(max_workers=config.workers, mp_context=context)
    pending = set()
    queue = iter(todo)
    try:
        for cell in queue:  # keep a short queue per worker so an interrupt leaves little unstarted work
            pending.add(pool.submit(work, cell))
            if len(pending) >= 2 * config.workers:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(work, nxt))
                yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
