"""PyBullet, imported once with the build-time banner its C module prints kept off the user's terminal."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from types import ModuleType


def _import_quietly() -> ModuleType:
    # The banner is written by C code straight to the process's file descriptors, so Python-level
    # redirection cannot catch it: point fds 1 and 2 at /dev/null for the import, flush C's buffers,
    # then put them back. Nothing else runs this early in a process, so no other output is lost.
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no stdout or stderr to protect
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet

        with contextlib.suppress(Exception):
            ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
    return pybullet


pb = _import_quietly()
