"""Progress bars on stderr (stdout stays clean for --json), silent when asked."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Protocol


class ByteProgress(Protocol):
    """Receives byte counts of one long transfer."""

    def advance(self, n: int) -> None: ...


class _Silent:
    def advance(self, n: int) -> None:
        pass


@contextmanager
def byte_progress(label: str, total: int, enabled: bool = True) -> Iterator[ByteProgress]:
    """A bar of `total` bytes on stderr; a no-op when disabled."""
    if not enabled:
        yield _Silent()
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        DownloadColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
        TransferSpeedColumn,
    )

    global _active_console
    console = Console(file=sys.stderr)
    columns = (TextColumn("{task.description}"), BarColumn(), DownloadColumn(), TransferSpeedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(label, total=total)

        class _Bar:
            def advance(self, n: int) -> None:
                bar.advance(task, n)

        _active_console = console
        try:
            yield _Bar()
        finally:
            _active_console = None


_active_console: Any = None


def note(message: str) -> None:
    """A progress or log line for people: always stderr (above a live bar, if one is showing)."""
    if _active_console is not None:
        _active_console.print(message, markup=False, highlight=False)
    else:
        print(message, file=sys.stderr, flush=True)
