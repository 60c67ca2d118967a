"""Polling for a condition in tests: `wait_for` fails the test, naming what it waited for, at its deadline."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

# Deadlines are generous on purpose: they exist to end a hung test, never to measure speed, and a 2-core
# machine running other work can be many times slower than an idle one.
GENEROUS_S = 120.0


def wait_for(predicate: Callable[[], object], timeout: float = GENEROUS_S, what: str = "the condition",
             every: float = 0.02) -> None:
    """Poll `predicate` until it is true; fail with "timed out after N s waiting for <what>" if it never is."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() >= deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(every)
