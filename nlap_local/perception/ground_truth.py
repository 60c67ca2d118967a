"""The ground-truth describer (the mock VLM): names from the benchmark's labels, geometry from segmentation masks."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from nlap_local.env.view import ARRANGEMENT, FRONT_VIEW
from nlap_local.perception.base import DescriberError
from nlap_local.perception.description import (
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)
from nlap_local.perception.space import SCALE, in_space, pixel_to_space, rotation_degrees
from nlap_local.sim.vocab import SHAPES

if TYPE_CHECKING:
    from nlap_local.env.privileged import ObjectLabel, Privileged
    from nlap_local.env.view import EpisodeView, PromptPicture

LISTING_TAG = 0x11571  # mixed with the episode seed: the listing shuffle never shares a stream with anything else
ENVIRONMENT = "environment"
# The vocabulary's symmetry is the sampling value (pi/4 for blocks, spec 3.1 "sic"); a cube looks the same
# every quarter turn, and a perfect describer can only report what it sees.
VISUAL_SYMMETRY = {"block": math.pi / 2, "shorter block": math.pi / 2, "small block": math.pi / 2}


@dataclass(frozen=True)
class Mask:
    """Where one body's pixels are in one image: centroid (row, col), inclusive bounds, pixel count."""

    row: float
    col: float
    rows: tuple[int, int]
    cols: tuple[int, int]
    pixels: int

    @property
    def position(self) -> Point:
        """The centroid in the LLM's space."""
        return Point(*in_space(*pixel_to_space(self.row, self.col)))

    @property
    def size(self) -> Extent:
        """The bounding box's width and height in the LLM's space."""
        return Extent((self.cols[1] - self.cols[0] + 1) * SCALE, (self.rows[1] - self.rows[0] + 1) * SCALE)


def mask_of(segm: np.ndarray, body: int) -> Mask | None:
    """The mask of `body` in a segmentation image, or None when none of it is visible."""
    rows, cols = np.nonzero(segm == body)
    if len(rows) == 0:
        return None
    return Mask(float(rows.mean()), float(cols.mean()), (int(rows.min()), int(rows.max())),
                (int(cols.min()), int(cols.max())), len(rows))


@dataclass(frozen=True)
class Subject:
    """One object an image shows: its id in that image's segmentation, its label, its yaw if reported."""

    segm: int
    label: ObjectLabel
    yaw: float | None = None


@dataclass
class Numbering:
    """Hands out ids across the episode and keeps the side maps (mutable; one per description)."""

    next_id: int = 1
    id_to_key: dict[int, str] = field(default_factory=dict)
    id_to_segm: dict[int, int] = field(default_factory=dict)

    def take(self, key: str | None, segm: int | None = None) -> int:
        out = self.next_id
        self.next_id += 1
        if key is not None:
            self.id_to_key[out] = key
        if segm is not None:
            self.id_to_segm[out] = segm
        return out


def listing_rng(seed: int) -> np.random.Generator:
    """The episode's rng for the order scene objects are listed in (depends on the episode seed only)."""
    return np.random.default_rng([seed, LISTING_TAG])


def describe_image(name: str, kind: str, segm: np.ndarray, subjects: Sequence[Subject], ids: Numbering, *,
                   rng: np.random.Generator, scene_bodies: bool = False, role: str = ARRANGEMENT) -> ImageDescription:
    """One image: scene objects shuffled, invisible ones left out, ids numbered in listing order.

    Object images (one object alone) give a size but no position. `scene_bodies` records the segmentation
    ids of the current scene in `ids.id_to_segm`.
    """
    order = list(rng.permutation(len(subjects))) if kind == "scene" else list(range(len(subjects)))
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


def symmetry_of(shape: str) -> float | None:
    """The rotation after which the shape looks the same (None: never; 0: at every angle)."""
    return VISUAL_SYMMETRY.get(shape, SHAPES[shape].symmetry)


def prompt_order(pictures: Sequence[PromptPicture]) -> list[PromptPicture]:
    """Object images first, then scene images (frames), each in prompt order: the order ids are numbered in."""
    return [p for p in pictures if p.kind == "object"] + [p for p in pictures if p.kind != "object"]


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
        with_yaw = view.facts.rotates if self.rotation is None else self.rotation
        rng = listing_rng(view.seed)
        ids = Numbering()
        images = []
        for picture in prompt_order(view.prompt.pictures):
            scene = picture.kind == "scene"
            subjects = [Subject(segm, label, label.yaw if with_yaw and scene else None)
                        for segm, label in privileged.picture_labels(picture.name).items()]
            images.append(describe_image(picture.name, picture.kind, picture.views[FRONT_VIEW].segm, subjects, ids,
                                         rng=rng, role=picture.role))
        subjects = [Subject(segm, label, label.yaw if with_yaw else None)
                    for segm, label in privileged.scene_labels().items()]
        front = view.observe((FRONT_VIEW,))[FRONT_VIEW].segm
        environment = describe_image(ENVIRONMENT, "scene", front, subjects, ids, rng=rng, scene_bodies=True)
        return EpisodeDescription(view.prompt.text, tuple(images), environment, ids.id_to_segm, ids.id_to_key)
