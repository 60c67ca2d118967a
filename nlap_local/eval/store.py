"""Append-only episode records (JSON lines): durable per record, resumable, and safe against torn writes."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nlap_local.core.errors import NlapError

CELL_FIELDS = ("task", "level", "seed", "model", "condition", "describer", "bench")
# Cell fields records gained later, with the value every older record has: before benches, all were the kit's.
LATER_FIELDS = {"bench": "kit"}
# 2: records carry schema, fingerprint, settings, decoding, packages, an integer task_version and task_code.
# Records without a schema field are schema 1 (task_version was a hash of the task's module).
RECORD_SCHEMA = 2


def record_schema(record: Mapping[str, Any]) -> int:
    """The schema a record was written with."""
    return int(record.get("schema", 1))


class StoreError(NlapError):
    """A record file that cannot be read or written."""


def cell_key(record: Mapping[str, Any]) -> tuple[str, ...]:
    """The identity of a sweep cell: one record per key."""
    missing = [f for f in CELL_FIELDS if f not in record and f not in LATER_FIELDS]
    if missing:
        raise StoreError(f"A record lacks the cell fields {', '.join(missing)}.")
    return tuple(str(record.get(f, LATER_FIELDS.get(f))) for f in CELL_FIELDS)


@dataclass(frozen=True)
class LoadReport:
    """What loading found: the last complete record of each cell (in the order cells first appeared), and
    how many torn bytes or superseded lines were set aside. A cell gets a second record only when it was
    run again on purpose (`nlap eval --rerun-changed`); the newer one counts."""

    records: tuple[dict[str, Any], ...]
    torn_tail_bytes: int
    duplicates: int


class RecordStore:
    """One JSONL file; each record is one line, written with a single append and fsync'ed.

    A process killed mid-write leaves at most one incomplete last line. `open()` detects it and
    truncates it away, so the episode it belonged to is simply run again.
    """

    def __init__(self, path: Path):
        self.path = path

    def load(self, repair: bool = True) -> LoadReport:
        """Read every complete record; with `repair`, cut a torn last line off the file."""
        if not self.path.exists():
            return LoadReport((), 0, 0)
        try:
            data = self.path.read_bytes()
        except OSError as exc:
            raise StoreError(f"Cannot read the record file {self.path}: {exc.strerror or exc}.") from exc
        end = data.rfind(b"\n") + 1  # everything after the last newline is a torn write
        torn = len(data) - end
        latest: dict[tuple[str, ...], dict[str, Any]] = {}
        duplicates = 0
        for number, line in enumerate(data[:end].splitlines(), start=1):
            record = self._parse(line, number)
            key = cell_key(record)
            duplicates += key in latest
            latest[key] = record  # dicts keep the first insertion's place: cells stay in run order
        records = list(latest.values())
        if torn and repair:
            with self.path.open("r+b") as handle:
                handle.truncate(end)
                handle.flush()
                os.fsync(handle.fileno())
        return LoadReport(tuple(records), torn, duplicates)

    def _parse(self, line: bytes, number: int) -> dict[str, Any]:
        try:
            record = json.loads(line)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise StoreError(f"{self.path}:{number}: not a JSON record ({exc}); the file was edited or damaged "
                             "by something other than nlap. Move it aside to start the sweep afresh.") from exc
        if not isinstance(record, dict):
            raise StoreError(f"{self.path}:{number}: a record must be a JSON object.")
        return record

    def done_keys(self) -> set[tuple[str, ...]]:
        """Cells that already have a complete record."""
        return {cell_key(r) for r in self.load().records}

    def append(self, record: Mapping[str, Any]) -> None:
        """Write one record durably: the whole line in one write() on an O_APPEND descriptor, then fsync.

        A write the disk refuses (full, or a file size limit) is cut back off the file at once, so the file
        keeps only complete records; if even that fails, the next load cuts the torn line.
        """
        cell_key(record)
        line = (json.dumps(record, ensure_ascii=False, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise StoreError(f"Cannot open the record file {self.path}: {exc.strerror or exc}.") from exc
        end = os.fstat(fd).st_size  # one writer per run folder: this is where the record starts
        try:
            _write(fd, line, self.path)
            os.fsync(fd)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, end)
                os.fsync(fd)
            raise StoreError(f"Writing a record to {self.path} failed: {exc.strerror or exc} (is the disk full?). "
                             "The records already written are intact.",
                             hint="Free some space, then run the same command again to resume.") from exc
        finally:
            os.close(fd)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.load(repair=False).records)


TORN_WRITE_ENV = "NLAP_TEST_TORN_WRITE"  # tests only: "N" makes this process's N-th record write stop halfway
_appends = 0


def _write(fd: int, line: bytes, path: Path) -> None:
    """All of `line`: one write() in practice; a short one (a nearly full disk) is continued until the
    kernel reports why it cannot take more."""
    global _appends
    _appends += 1
    if os.environ.get(TORN_WRITE_ENV) == str(_appends):
        _torn_write(fd, line, path)
    rest = memoryview(line)
    while rest:
        written = os.write(fd, rest)
        if written == 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        rest = rest[written:]


def _torn_write(fd: int, line: bytes, path: Path) -> None:
    # what a process killed inside write() leaves behind: half a line on disk; then wait for the kill
    os.write(fd, line[: len(line) // 2])
    os.fsync(fd)
    path.with_name(path.name + ".torn").touch()
    time.sleep(600)
    raise SystemExit(f"{TORN_WRITE_ENV}: the test did not kill this process")
