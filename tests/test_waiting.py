"""The tests' polling helper: it returns once the condition holds and fails the test, naming it, at the deadline."""

from __future__ import annotations

import itertools

import pytest

from tests.waiting import wait_for


def test_returns_as_soon_as_the_condition_holds() -> None:
    polls = itertools.count(1)
    wait_for(lambda: next(polls) >= 3, timeout=60, what="the third poll", every=0)
    assert next(polls) == 4  # polled exactly three times


def test_fails_at_the_deadline_naming_what_it_waited_for() -> None:
    with pytest.raises(pytest.fail.Exception, match=r"timed out after 0\.05 s waiting for the moon"):
        wait_for(lambda: False, timeout=0.05, what="the moon")
