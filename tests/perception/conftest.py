"""Episodes described once per test session, with the simulator facts the tests check them against."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from nlap_local.perception.description import EpisodeDescription
from nlap_local.tasks import TASK_IDS, get_task
from nlap_local.tasks.spec import EpisodeSpec, ObjectSpec
from tests.sides import described

SEEDS = (0, 1, 2)


@dataclass(frozen=True, eq=False)
class Case:
    """One described episode and the truth behind it (the world itself is closed)."""

    task: str
    seed: int
    spec: EpisodeSpec
    description: EpisodeDescription
    front: np.ndarray  # segmentation of the current scene's front view
    bodies: dict[int, ObjectSpec]  # body id -> spec
    footprint_centre: dict[int, tuple[float, float]]  # body id -> area centroid of its footprint (m)
    yaw: dict[int, float]
    prompt_front: dict[str, np.ndarray]  # prompt image name -> front segmentation
    prompt_bodies: dict[str, dict[int, ObjectSpec]]
    again: str  # the text of a second describe() of the same built episode


def area_centroid(polygons: list[np.ndarray]) -> tuple[float, float]:
    area = cx = cy = 0.0
    for poly in polygons:
        x, y = poly[:, 0], poly[:, 1]
        x1, y1 = np.roll(x, -1), np.roll(y, -1)
        cross = x * y1 - x1 * y
        area += cross.sum() / 2
        cx += ((x + x1) * cross).sum() / 6
        cy += ((y + y1) * cross).sum() / 6
    return cx / area, cy / area


def build_case(task_id: str, seed: int) -> Case:
    task = get_task(task_id)
    spec = task.sample(seed, task.levels[0])
    with task.build(spec) as episode:
        description = described(task, episode)
        again = described(task, episode).to_text()
        bodies = episode.scene_objects()
        prompt = episode.render_prompt()
        return Case(task_id, seed, spec, description, episode.render_views()["front"].segm, bodies,
                    {b: area_centroid(episode.world.footprints([b])) for b in bodies},
                    {b: episode.world.pose(b).yaw for b in bodies},
                    {n: r.images["front"].segm for n, r in prompt.items()},
                    {n: r.bodies for n, r in prompt.items()}, again)


@pytest.fixture(scope="session")
def cases() -> list[Case]:
    """Every task at its first level, three seeds each (about 3 s)."""
    return [build_case(t, s) for t in TASK_IDS for s in SEEDS]
