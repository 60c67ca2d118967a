"""One writer per run folder: `nlap eval` holds an flock on RUN/.lock while it runs; a second one is refused."""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from nlap_local.core.errors import NlapError

LOCK_FILE = ".lock"


class RunFolderBusy(NlapError):
    """Another process is writing this run folder."""


@contextmanager
def run_folder_lock(run_dir: Path) -> Iterator[None]:
    """Hold RUN/.lock for the block. The kernel drops an flock when its holder exits, SIGKILL included, so a
    crashed sweep never leaves a stale lock behind; the file itself stays, naming the last holder."""
    from nlap_local.eval.store import StoreError

    path = run_dir / LOCK_FILE
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise StoreError(f"Cannot write the run folder {run_dir}: {exc.strerror or exc}"
                         + (f" ({exc.filename})." if exc.filename else "."),
                         hint="Choose a writable folder with --out.") from exc
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "a process that did not say which"
        os.close(fd)
        raise RunFolderBusy(
            f"{run_dir} is being written by another nlap eval ({holder}); two writers would run the same "
            "episodes twice.",
            hint="Wait for it to finish, or stop it (Ctrl-C keeps every finished episode) and run again; "
                 "use another --out for a separate sweep.") from None
    try:
        try:  # who holds it, for the refusal's message; a full disk must not stop the sweep here
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()}, since {time.strftime('%Y-%m-%dT%H:%M:%S%z')}\n".encode())
        except OSError:
            pass
        yield
    finally:
        os.close(fd)
