"""Test helpers: fixture episode descriptions (plain JSON) written from, and read back into, the dataclasses."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from nlap_local.perception.description import (
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "policy" / "episodes"
FIXTURE_SEED = 0


def image_to_dict(image: ImageDescription) -> dict[str, Any]:
    return {"name": image.name, "kind": image.kind, "objects": [o.to_dict() for o in image.objects]}


def image_from_dict(data: dict[str, Any], task: str | None = None) -> ImageDescription:
    objects = []
    for o in data["objects"]:
        pos, size = o.get("center_position"), o.get("size")
        objects.append(ObjectDescription(o["id"], o["shape"], o["texture"],
                                         Point(pos["x"], pos["y"]) if pos else None,
                                         Extent(size["width"], size["height"]) if size else None, o.get("rotation")))
    if task is None:
        return ImageDescription(data["name"], data["kind"], tuple(objects))
    from nlap_local.tasks import get_task

    return ImageDescription(data["name"], data["kind"], tuple(objects), get_task(task).picture_role(data["name"], data["kind"]))


def load_fixture(task: str) -> tuple[EpisodeDescription, int]:
    """The stored description of `task`'s fixture episode (its pictures' roles from the task) and its step budget."""
    data = json.loads((FIXTURES / f"{task}.json").read_text())
    description = EpisodeDescription(data["prompt"], tuple(image_from_dict(i, task) for i in data["prompt_images"]),
                                     image_from_dict(data["environment"]))
    return description, data["step_budget"]


def write_fixtures() -> None:
    """Regenerate the fixture descriptions (seed 0 of every task at its first level): python tests/policy/helpers.py"""
    from nlap_local.eval.benches import get_bench
    from nlap_local.perception import describe

    FIXTURES.mkdir(parents=True, exist_ok=True)
    kit = get_bench("kit")
    for task_id in kit.task_ids():
        level = kit.levels(task_id)[0]
        with kit.open(task_id, level, FIXTURE_SEED) as episode:
            d = describe(episode.view, privileged=episode.privileged)
        record = {"task": task_id, "level": level, "seed": FIXTURE_SEED, "step_budget": kit.facts(task_id).step_budget,
                  "prompt": d.prompt, "prompt_images": [image_to_dict(i) for i in d.prompt_images],
                  "environment": image_to_dict(d.environment), "text": d.to_text()}
        (FIXTURES / f"{task_id}.json").write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    write_fixtures()
