"""A sweep's model episodes on a Ray cluster: one actor per node keeps its model loaded, the driver writes."""

from __future__ import annotations

import tempfile
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.core.errors import MissingExtraError, NlapError

if TYPE_CHECKING:
    from nlap_local.backends.protocol import Backend
    from nlap_local.eval.sweep import Cell, SweepConfig

UNIT_FACTOR = 2  # a unit holds this many times `parallel` episodes: enough to keep a batch full
MAX_TRIES = 3  # a unit whose actor died this often is a failure of the unit, not of a node


class RayExecutorError(NlapError):
    """The cluster cannot run the sweep (no node left, a unit that kills every actor it meets)."""


@dataclass(frozen=True)
class Unit:
    """Episodes handed to one actor at once: consecutive cells of one model that share the in-context example
    and the condition, so the actor's prefix cache pays as in the local executor."""

    number: int
    cells: tuple[Cell, ...]
    tries: int = 0


def require_ray() -> Any:
    """The ray module, or the install hint."""
    try:
        import ray
    except ImportError as exc:
        raise MissingExtraError("ray", "ray", "Running a sweep on a Ray cluster (--executor ray)") from exc
    return ray


def units(config: SweepConfig, todo: Sequence[Cell]) -> list[Unit]:
    """The model cells of `todo` in run order, cut into units (never across a model, example or condition)."""
    from nlap_local.eval.benches import get_bench

    def example(cell: Cell) -> str:
        return get_bench(cell.bench).facts(cell.task).example_task

    size = max(1, UNIT_FACTOR * config.parallel)
    out: list[Unit] = []
    current: list[Cell] = []
    for cell in todo:
        key = (cell.model, example(cell), cell.condition)
        if current and (len(current) >= size or (current[0].model, example(current[0]),
                                                 current[0].condition) != key):
            out.append(Unit(len(out), tuple(current)))
            current = []
        current.append(cell)
    if current:
        out.append(Unit(len(out), tuple(current)))
    return out


class CellWorker:
    """The actor: a PlannerCells over a scratch folder on its node. It returns each record with the files the
    record names (transcript, GIF) as bytes, so that only the driver writes the run folder."""

    def __init__(self, config: SweepConfig, factory: Callable[[str], Backend] | None) -> None:
        from nlap_local.eval.runner import PlannerCells

        self._scratch = Path(tempfile.mkdtemp(prefix="nlap-ray-"))
        self._config, self._factory = config, factory
        self._cells = PlannerCells(config, self._scratch, factory)
        self._ready: set[str] = set()

    def _fetch(self, model: str) -> None:
        """The model's file in this node's cache: pulled from the catalog's sources (checksummed) unless it is
        there and verified already, or NLAP_HOME points to a shared folder holding it. A server model needs none."""
        if model in self._ready or self._factory is not None:
            return
        from nlap_local.backends.fetch import pull
        from nlap_local.backends.modelref import resolve_model

        entry = resolve_model(model)
        if (self._config.backend or entry.backends[0]) != "openai_http":
            pull(entry, show_progress=False)
        self._ready.add(model)

    def run(self, cells: Sequence[Cell]) -> list[tuple[dict[str, Any], dict[str, bytes]]]:
        """The unit's records, in the order they finished, each with its files (path in the run -> bytes)."""
        import socket

        for model in dict.fromkeys(c.model for c in cells):
            self._fetch(model)
        out = []
        for record in self._cells.stream(list(cells)):
            files: dict[str, bytes] = {}
            transcript = record.get("transcript")
            if transcript:
                path = self._scratch / transcript
                for item in (path, path.with_suffix(".gif")):
                    if item.is_file():
                        files[item.relative_to(self._scratch).as_posix()] = item.read_bytes()
                        item.unlink()
            out.append(({**record, "ray_node": socket.gethostname()}, files))
        return out


def ray_records(config: SweepConfig, run_dir: Path, todo: Sequence[Cell],
                factory: Callable[[str], Backend] | None = None,
                note: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    """The model cells of `todo`, run on the Ray cluster at `config.address` (None: a Ray started here for this
    sweep; "auto": the one `ray start` made on this machine). One actor per node with a CPU; each takes a unit,
    returns its records, and takes the next. An actor that dies (its node lost) loses only its unit, which
    runs again on another actor; nothing is written twice, since only this driver writes. Files the records
    name are written before the record is yielded (the caller appends it)."""
    ray = require_ray()
    started = not ray.is_initialized()
    if started:
        ray.init(address=config.address, namespace="nlap", log_to_driver=False, include_dashboard=False,
                 configure_logging=False)
    try:
        yield from _drive(ray, config, run_dir, todo, factory, note or (lambda _: None))
    finally:
        if started:
            ray.shutdown()


def _drive(ray: Any, config: SweepConfig, run_dir: Path, todo: Sequence[Cell],
           factory: Callable[[str], Backend] | None, note: Callable[[str], None]) -> Iterator[dict[str, Any]]:
    from ray.exceptions import ActorDiedError, ActorUnavailableError, RayActorError, RayTaskError

    lost = (RayActorError, ActorDiedError, ActorUnavailableError)
    queue = deque(units(config, todo))
    if not queue:
        return
    remote = ray.remote(CellWorker).options(num_cpus=1, max_restarts=0, max_task_retries=0,
                                            scheduling_strategy="SPREAD")
    nodes = _live_nodes(ray)
    if not nodes:
        raise RayExecutorError("The Ray cluster has no live node with a CPU to run episodes on.",
                               hint="Start one with `ray start`, or check --address.")
    plain = replace(config, executor="local")  # the actors run the local executor's PlannerCells
    idle = [remote.remote(plain, factory) for _ in range(min(len(nodes), len(queue)))]
    note(f"eval: Ray cluster with {len(nodes)} node(s); {len(idle)} actor(s), {len(queue)} unit(s) of work")
    busy: dict[Any, tuple[Any, Unit]] = {}  # a unit's result ref -> (its actor, the unit)

    def hand_out() -> None:
        while queue and idle:
            unit = queue.popleft()
            actor = idle.pop()
            busy[actor.run.remote(list(unit.cells))] = (actor, unit)

    hand_out()
    while busy:
        ready, _ = ray.wait(list(busy), num_returns=1)
        actor, unit = busy.pop(ready[0])
        try:
            results = ray.get(ready[0])
        except RayTaskError as exc:  # the unit itself failed (a missing model file...): say it as the kit does
            cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else None
            if isinstance(cause, NlapError):
                raise cause from None
            raise
        except lost as exc:
            tries = unit.tries + 1
            if tries >= MAX_TRIES:
                raise RayExecutorError(f"Unit {unit.number} ({len(unit.cells)} episodes of {unit.cells[0].model}) "
                                       f"lost its actor {tries} times; the last time: {exc}") from None
            queue.appendleft(replace(unit, tries=tries))  # none of its records was written: all run again
            note(f"eval: an actor died ({type(exc).__name__}); its {len(unit.cells)} episodes run again")
            if not busy and not idle:  # no actor left: a new one, on a node that is still alive
                if not _live_nodes(ray):
                    raise RayExecutorError("Every node of the Ray cluster is gone; the finished episodes are saved.",
                                           hint="Start the nodes again and resume with the same command.") from None
                idle.append(remote.remote(plain, factory))
            hand_out()
            continue
        idle.append(actor)
        hand_out()
        for record, files in results:
            for relative, data in files.items():
                target = run_dir / relative
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            yield record

def _live_nodes(ray: Any) -> list[dict[str, Any]]:
    return [n for n in ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) >= 1]
