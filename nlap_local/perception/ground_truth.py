"""The ground-truth describer (the mock VLM): names from the benchmark's labels, geometry from segmentation masks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from nlap_local.env.view import ARRANGEMENT, FRONT_VIEW
from nlap_local.perception.base import DescriberError
from nlap_local.perception.description import EpisodeDescription, ImageDescription, ObjectDescription
from nlap_local.perception.segments import Numbering, describe_pictures, listing_order, mask_of, symmetry_of
from nlap_local.perception.space import rotation_degrees

if TYPE_CHECKING:
    import numpy as np

    from nlap_local.env.privileged import ObjectLabel, Privileged
    from nlap_local.env.view import CameraImage, EpisodeView


@dataclass(frozen=True)
class Subject:
    """One object an image shows: its id in that image's segmentation, its label, its yaw if reported."""

    segm: int
    label: ObjectLabel
    yaw: float | None = None


def describe_image(name: str, kind: str, segm: np.ndarray, subjects: Sequence[Subject], ids: Numbering, *,
                   rng: np.random.Generator, scene_bodies: bool = False, role: str = ARRANGEMENT) -> ImageDescription:
    """One image: scene objects shuffled, invisible ones left out, ids numbered in listing order.

    Object images (one object alone) give a size but no position. `scene_bodies` records the segmentation
    ids of the current scene in `ids.id_to_segm`.
    """
    order = listing_order(kind, len(subjects), rng)
    objects = []
    for index in order:
        subject = subjects[index]
        mask = mask_of(segm, subject.segm)
        if mask is None:  # wholly occluded: a real VLM would not see it either
            continue
        obj_id = ids.take(subject.label.key, subject.segm if scene_bodies else None)
        label = subject.label
        rotation = None if subject.yaw is None else rotation_degrees(subject.yaw, symmetry_of(label.shape))
        objects.append(ObjectDescription(obj_id, label.shape, label.texture,
                                         mask.position if kind == "scene" else None, mask.size, rotation))
    return ImageDescription(name, kind, tuple(objects), role)


@dataclass(frozen=True)
class GroundTruth:
    """Deterministic describer from the benchmark's labels: what a perfect VLM would read off the front images.

    `rotation` reports each scene object's rotation (None: only for tasks whose success depends on yaw).
    """

    rotation: bool | None = None

    @property
    def needs_privileged(self) -> bool:
        return True

    def describe(self, view: EpisodeView, seed: int, privileged: Privileged | None = None) -> EpisodeDescription:
        """`seed` is unused: the only randomness, the listing order, comes from the episode's seed."""
        if privileged is None:
            raise DescriberError(f"The ground-truth describer reads the benchmark's labels, and the "
                                 f"'{view.bench}' bench offers none for this episode.",
                                 hint="Use a describer that reads pictures, or a bench with privileged access.")
        labels = privileged  # a name the closure below sees as narrowed to not None

        def read(name: str, kind: str, views: Mapping[str, CameraImage], ids: Numbering, rng: np.random.Generator,
                 *, with_yaw: bool, scene_bodies: bool, role: str) -> ImageDescription:
            found = labels.scene_labels() if scene_bodies else labels.picture_labels(name)
            subjects = [Subject(segm, label, label.yaw if with_yaw else None) for segm, label in found.items()]
            return describe_image(name, kind, views[FRONT_VIEW].segm, subjects, ids, rng=rng,
                                  scene_bodies=scene_bodies, role=role)

        with_yaw = view.facts.rotates if self.rotation is None else self.rotation
        return describe_pictures(view, read, with_yaw=with_yaw, cameras=(FRONT_VIEW,))
