"""Fixtures for the simulator tests: worlds are reused within a module (a PyBullet client costs ~40 ms)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from nlap_local.sim.world import World, WorldConfig


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    """A suction world, wiped by each test that uses it."""
    with World() as w:
        yield w


@pytest.fixture(scope="module")
def spatula_world() -> Iterator[World]:
    with World(WorldConfig(end_effector="spatula")) as w:
        yield w
