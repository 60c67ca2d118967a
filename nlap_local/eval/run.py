"""Running a sweep: skip finished cells, run the rest (baselines in parallel workers), append each record."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.core.errors import NlapError
from nlap_local.eval.estimate import Pacer, Plan, plan_for
from nlap_local.eval.progress import SweepBar, Tally
from nlap_local.eval.store import RecordStore, StoreError, cell_key
from nlap_local.eval.sweep import Cell, SweepConfig, cells
from nlap_local.policy.execute import BACKEND_ERROR

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend

RECORDS = "records.jsonl"
SWEEP_FILE = "sweep.json"


class SweepInterrupted(NlapError):
    """Ctrl-C during a sweep: what is done is kept; the same command resumes."""

    exit_code = 130


class SettingsChanged(NlapError):
    """A resume whose settings would give some finished cells a different result than their records."""

    exit_code = 2


@dataclass(frozen=True)
class SweepResult:
    """What one invocation did."""

    run_dir: Path
    total: int
    skipped: int  # finished before this invocation
    ran: int
    torn_tail_bytes: int
    seconds: float
    backend_failures: int = 0  # episodes of this invocation whose model server failed (reason backend_error)
    rerun_changed: int = 0  # finished cells run again because their settings had changed (--rerun-changed)
    retried: int = 0  # finished cells run again because their model server had failed them (--retry-errors)
    planned_seconds: float | None = None  # the ETA before the first episode (None: no pace for some of them)


def store_for(run_dir: Path) -> RecordStore:
    return RecordStore(run_dir / RECORDS)


def load_run_config(run_dir: Path) -> SweepConfig:
    """The sweep a run folder was started with (for `nlap eval --resume RUN`)."""
    from nlap_local.eval.sweep import validate

    path = run_dir / SWEEP_FILE
    if not path.is_file():
        raise NlapError(f"{run_dir} is not a sweep run folder (it has no {SWEEP_FILE}).")
    data = json.loads(path.read_text(encoding="utf-8"))
    for kept in ("schema", "packages"):  # what the sweep ran with, not settings
        data.pop(kept, None)
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    return validate(SweepConfig(**fields, source=str(path)))


def _write_config(run_dir: Path, config: SweepConfig) -> None:
    from nlap_local.core.packages import package_versions
    from nlap_local.eval.store import RECORD_SCHEMA

    path = run_dir / SWEEP_FILE
    document = {"schema": RECORD_SCHEMA, **config.to_dict(), "packages": package_versions()}
    text = json.dumps(document, indent=2) + "\n"
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        if path.is_file() and path.read_text(encoding="utf-8") != text:
            # a changed sweep in the same folder: keep the earlier config beside it, records stay valid per cell
            previous = run_dir / "sweep.previous.json"
            previous.write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise StoreError(f"Cannot write the run folder {run_dir}: {exc.strerror or exc}"
                         + (f" ({exc.filename})." if exc.filename else "."),
                         hint="Choose a writable folder with --out.") from exc


def _check_models(config: SweepConfig, todo: list[Cell]) -> None:
    """Every model file the remaining cells need is checked before the first episode (baselines included) runs."""
    from nlap_local.backends.factory import check_model

    for model in dict.fromkeys(c.model for c in todo if not c.is_baseline):
        check_model(model, config.backend)


def changed_cells(config: SweepConfig, records: Sequence[Mapping[str, Any]]) -> list[tuple[Cell, list[str]]]:
    """The sweep's cells whose record was produced with other settings than `config` now gives them,
    each with the settings that differ ("decoding.max_tokens: 1024 -> 512")."""
    from nlap_local.eval.fingerprint import Fingerprints, changes

    by_key = {cell_key(r): r for r in records}
    prints = Fingerprints(config)
    out = []
    for cell in cells(config):
        record = by_key.get(cell.key)
        if record is not None and record.get("fingerprint") != prints.of(cell):
            out.append((cell, changes(record.get("settings"), prints.settings(cell))))
    return out


def _refuse_changed(run_dir: Path, changed: list[tuple[Cell, list[str]]]) -> SettingsChanged:
    from nlap_local.eval.fingerprint import summarize

    lines = "\n".join(f"  {line}" for line in summarize([c[1] for c in changed]))
    return SettingsChanged(
        f"{len(changed)} finished episode(s) in {run_dir} were produced with other settings than this sweep "
        f"gives them now:\n{lines}\nResuming would mix results of different settings in one run.",
        hint=f"Write the new settings to a new run folder with --out, or add --rerun-changed to run exactly "
             f"those {len(changed)} episode(s) again here (their new records replace the old ones).")


def run_sweep(config: SweepConfig, run_dir: Path, *, progress: bool = True,
              on_record: Callable[[Mapping[str, Any]], None] | None = None,
              factory: Callable[[str], Backend] | None = None, rerun_changed: bool = False,
              retry_errors: bool = False) -> SweepResult:
    """Run every cell of `config` that `run_dir` has no record of; records are appended as each finishes.

    A cell whose record was made with other settings (its fingerprint differs) stops the sweep before
    anything runs, naming the changed settings; with `rerun_changed` those cells run again instead. With
    `retry_errors` the cells whose model server failed them (reason backend_error: an outage, not a model
    result) run again too; the new record replaces the old. A second process on the same folder is refused.
    """
    from nlap_local.eval.run_lock import run_folder_lock

    with run_folder_lock(run_dir):
        return _run_locked(config, run_dir, progress, on_record, factory, rerun_changed, retry_errors)


def plan_sweep(config: SweepConfig, run_dir: Path, *, rerun_changed: bool = False,
               retry_errors: bool = False) -> Plan:
    """What `run_sweep` with the same arguments would run in `run_dir` now, and its ETA; runs and writes
    nothing (a resume it would refuse is refused here too)."""
    store = store_for(run_dir)
    records = store.load(repair=False).records if store.path.is_file() else []
    todo, _, _ = _todo(config, run_dir, records, rerun_changed, retry_errors)
    return plan_for(Pacer(config, records), len(cells(config)), todo)


def _todo(config: SweepConfig, run_dir: Path, records: Sequence[Mapping[str, Any]], rerun_changed: bool,
          retry_errors: bool) -> tuple[list[Cell], set[tuple[str, ...]], set[tuple[str, ...]]]:
    """The cells to run, in run order, with the keys of those run again for changed settings and for a
    failed server; a resume whose settings changed is refused unless `rerun_changed`."""
    changed = changed_cells(config, records)
    if changed and not rerun_changed:
        raise _refuse_changed(run_dir, changed)
    redo = {cell.key for cell, _ in changed}
    wanted = {cell.key for cell in cells(config)}
    retry = {cell_key(r) for r in records if r.get("reason") == BACKEND_ERROR} & wanted if retry_errors \
        else set()
    done = {cell_key(r) for r in records} - redo - retry
    return [c for c in cells(config) if c.key not in done], redo, retry


def _run_locked(config: SweepConfig, run_dir: Path, progress: bool,
                on_record: Callable[[Mapping[str, Any]], None] | None, factory: Callable[[str], Backend] | None,
                rerun_changed: bool, retry_errors: bool) -> SweepResult:
    import time

    store = store_for(run_dir)
    before = store.load(repair=False).records if store.path.is_file() else ()
    todo, redo, retry = _todo(config, run_dir, before, rerun_changed, retry_errors)  # refused before any write
    _write_config(run_dir, config)
    loaded = store.load()  # the same records; a torn last line is cut off now
    if factory is None and config.executor == "local":  # a factory (tests) supplies its own backends; on Ray
        _check_models(config, todo)  # each node's actor checks its own files
    total = len(cells(config))
    pacer = Pacer(config, loaded.records)
    plan = plan_for(pacer, total, todo)
    tally = Tally(total, plan.done, plan.todo, pacer)
    clock = time.perf_counter()
    failures = 0
    with SweepBar(tally, enabled=progress) as bar:
        if loaded.torn_tail_bytes:
            bar.note(f"eval: cut a torn last record ({loaded.torn_tail_bytes} bytes); that episode runs again")
        if tally.done:
            bar.note(f"eval: resuming {run_dir}: {tally.done} of {total} episodes already done")
        if retry:
            bar.note(f"eval: running again {len(retry)} episode(s) whose model server failed them (--retry-errors)")
        for line in plan.lines():
            bar.note(f"eval: {line}")
        try:
            for record in _records(config, run_dir, todo, factory, bar.note):
                store.append(record)
                failures += record.get("reason") == BACKEND_ERROR
                bar.update(record)
                if on_record:
                    on_record(record)
        except KeyboardInterrupt:
            raise SweepInterrupted(
                f"Stopped after {tally.done} of {total} episodes; every finished episode is saved in "
                f"{store.path}.", hint="Run the same command again (or `nlap eval --resume "
                f"{run_dir}`) to resume where it stopped.") from None
    return SweepResult(run_dir, total, total - len(todo), tally.finished, loaded.torn_tail_bytes,
                       time.perf_counter() - clock, failures, len(redo), len(retry - redo), plan.seconds)


def _records(config: SweepConfig, run_dir: Path, todo: list[Cell], factory: Callable[[str], Backend] | None,
             note: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    """Baselines first (in `config.workers` processes when > 1), then model cells in one process, in run
    order, `config.parallel` episodes of a model in flight (records in the order they finish); with the Ray
    executor the model cells run on the cluster's actors instead (eval.ray_executor)."""
    from nlap_local.eval.runner import PlannerCells, with_batching

    baselines = [c for c in todo if c.is_baseline]
    models = [c for c in todo if not c.is_baseline]
    runner = PlannerCells(config, run_dir, factory)
    try:
        if baselines and config.workers > 1:
            records = _parallel(config, run_dir, baselines)
        else:
            records = (runner.run(c) for c in baselines)
        for record in records:
            yield with_batching(record, config)
        if config.executor == "ray":
            from nlap_local.eval.ray_executor import ray_records

            for record in ray_records(config, run_dir, models, factory, note):
                yield with_batching(record, config)
            return
        for group in _by_model(models):
            for record in runner.stream(group):
                yield with_batching(record, config)
    finally:
        runner.close()


def _by_model(todo: list[Cell]) -> Iterator[list[Cell]]:
    """Runs of consecutive cells of one model (a sweep's cells come grouped by model)."""
    group: list[Cell] = []
    for cell in todo:
        if group and cell.model != group[0].model:
            yield group
            group = []
        group.append(cell)
    if group:
        yield group


def _parallel(config: SweepConfig, run_dir: Path, todo: list[Cell]) -> Iterator[dict[str, Any]]:
    """Baseline cells over a process pool; records come back in completion order (the parent appends)."""
    import functools
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    from nlap_local.eval.runner import run_baseline_cell

    work = functools.partial(run_baseline_cell, config, str(run_dir))
    context = multiprocessing.get_context("forkserver")
    pool = ProcessPoolExecutor(max_workers=config.workers, mp_context=context, initializer=exit_with,
                               initargs=(os.getpid(),))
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


def exit_with(sweep_pid: int) -> None:
    """A worker's initializer: exit when the sweep process is gone. A worker blocks on its task queue and
    would outlive a sweep killed with SIGKILL (and keep the forkserver alive with it). A terminal's Ctrl-C
    reaches the whole process group; the sweep process handles it (it finishes the running cells and shuts
    the pool down), so a worker ignores it rather than die with a traceback mid-cell."""
    import signal
    import threading
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while _alive(sweep_pid):
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-sweep", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a killed process stays a zombie until its parent reaps it
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    except (OSError, IndexError):
        return True
