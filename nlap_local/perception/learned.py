"""The learned describer: shapes, textures and rotations read off segmented pictures by a small CNN (torch, CPU)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nlap_local.env.view import ARRANGEMENT, FRONT_VIEW, TOP_VIEW
from nlap_local.perception.base import DescriberError
from nlap_local.perception.crops import crop_views, segments
from nlap_local.perception.description import EpisodeDescription, ImageDescription, ObjectDescription
from nlap_local.perception.segments import Numbering, describe_pictures, listing_order, mask_of

if TYPE_CHECKING:
    import numpy as np

    from nlap_local.env.view import CameraImage, EpisodeView

WEIGHTS = Path(__file__).resolve().parent / "weights" / "learned.safetensors"
CARD = WEIGHTS.with_suffix(".json")  # sha256, training command, seeds, held-out accuracy, torch version
EXTRA = "hf"  # the optional dependency group of pyproject.toml that brings torch


@dataclass(frozen=True)
class Learned:
    """A small CNN trained on the kit's own renders reads each segmented object's shape, texture and rotation.

    Every segment of a picture's front view is cropped (front and top views, mask as a channel) and
    classified; segments it reads as no object (plane, table, effector) are left out. Centre and size come
    from the front mask exactly as ground truth's; `rotation` as ground truth's (None: where the task needs it).
    """

    rotation: bool | None = None

    @property
    def needs_privileged(self) -> bool:
        return False

    def provenance(self) -> dict[str, object]:
        """The weights' sha256 from their card: records name the weights that read them."""
        return {"weights_sha256": json.loads(CARD.read_text())["sha256"]}

    def describe(self, view: EpisodeView, seed: int, privileged: object = None) -> EpisodeDescription:
        """`seed` and `privileged` are unused: the listing order comes from the episode's seed, names from pixels."""
        reader = network(str(WEIGHTS))

        def read(name: str, kind: str, views: Mapping[str, CameraImage], ids: Numbering, rng: np.random.Generator,
                 *, with_yaw: bool, scene_bodies: bool, role: str) -> ImageDescription:
            return read_image(reader, name, kind, views[FRONT_VIEW], views.get(TOP_VIEW), ids, rng, with_yaw,
                              scene_bodies=scene_bodies, role=role)

        with_yaw = view.facts.rotates if self.rotation is None else self.rotation
        return describe_pictures(view, read, with_yaw=with_yaw, cameras=(FRONT_VIEW, TOP_VIEW))


def read_image(reader: Any, name: str, kind: str, front: CameraImage, top: CameraImage | None, ids: Numbering,
               rng: np.random.Generator, with_yaw: bool, *, scene_bodies: bool = False,
               role: str = ARRANGEMENT) -> ImageDescription:
    """One picture: its objects read by the network, listed as ground truth lists them (scenes shuffled)."""
    from nlap_local.perception.learned_net import BACKGROUND, read

    model, shapes, textures = reader
    bodies = segments(front)
    readings = read(model, shapes, textures, crop_views(front, top, bodies))
    found = [(body, r) for body, r in zip(bodies, readings, strict=True) if r.shape != BACKGROUND]
    objects = []
    for index in listing_order(kind, len(found), rng):
        body, reading = found[index]
        mask = mask_of(front.segm, body)
        assert mask is not None  # every body comes from this segmentation
        obj_id = ids.take(None, body if scene_bodies else None)
        objects.append(ObjectDescription(obj_id, reading.shape, reading.texture,
                                         mask.position if kind == "scene" else None, mask.size,
                                         reading.rotation if with_yaw else None))
    return ImageDescription(name, kind, tuple(objects), role)


@cache
def network(path: str) -> tuple[Any, list[str], list[str]]:
    """The shipped network (model, shapes, textures), loaded once after checking its sha256 against its card."""
    try:
        import torch  # noqa: F401
    except ImportError:
        raise DescriberError("The 'learned' describer runs a small CNN in torch, which is not installed.",
                             hint=f"pip install -e '.[{EXTRA}]'") from None
    from nlap_local.perception.learned_net import load, sha256_of

    weights = Path(path)
    card = weights.with_suffix(".json")
    if not weights.is_file() or not card.is_file():
        raise DescriberError(f"The learned describer's weights are missing ({weights}).",
                             hint="Train them with `nlap describers train` (or `make describer`).")
    expected = json.loads(card.read_text())["sha256"]
    if sha256_of(weights) != expected:
        raise DescriberError(f"The learned describer's weights {weights} do not match the sha256 on their card.",
                             hint="Retrain with `nlap describers train`, or restore both files from git.")
    return load(weights)
