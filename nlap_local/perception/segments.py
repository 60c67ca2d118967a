"""Label-free geometry of segmented pictures: object masks, the listing order, id numbering, visual symmetry."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from nlap_local.env.view import ARRANGEMENT
from nlap_local.perception.description import EpisodeDescription, Extent, ImageDescription, Point
from nlap_local.perception.space import SCALE, in_space, pixel_to_space
from nlap_local.sim.vocab import SHAPES

if TYPE_CHECKING:
    from nlap_local.env.view import CameraImage, EpisodeView, PromptPicture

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


def listing_order(kind: str, count: int, rng: np.random.Generator) -> list[int]:
    """The order the `count` objects of one image are listed in: shuffled in scenes, as given in object images."""
    return list(rng.permutation(count)) if kind == "scene" else list(range(count))


def symmetry_of(shape: str) -> float | None:
    """The rotation after which the shape looks the same (None: never; 0: at every angle)."""
    return VISUAL_SYMMETRY.get(shape, SHAPES[shape].symmetry)


def period_of(shape: str) -> int:
    """Degrees after which `shape` looks the same, as `space.rotation_degrees` folds it (0: at every angle)."""
    symmetry = symmetry_of(shape)
    if symmetry is not None and symmetry <= 0:
        return 0
    return 360 if symmetry is None or symmetry >= 2 * math.pi - 1e-9 else round(math.degrees(symmetry))


def prompt_order(pictures: Sequence[PromptPicture]) -> list[PromptPicture]:
    """Object images first, then scene images (frames), each in prompt order: the order ids are numbered in."""
    return [p for p in pictures if p.kind == "object"] + [p for p in pictures if p.kind != "object"]


class PictureReader(Protocol):
    """Describes one picture: its views by camera, the episode's numbering and listing rng, whether to read
    rotations, and whether it is the current scene (its segmentation ids are then kept in `ids`)."""

    def __call__(self, name: str, kind: str, views: Mapping[str, CameraImage], ids: Numbering,
                 rng: np.random.Generator, *, with_yaw: bool, scene_bodies: bool, role: str) -> ImageDescription: ...


def describe_pictures(view: EpisodeView, read: PictureReader, *, with_yaw: bool,
                      cameras: tuple[str, ...]) -> EpisodeDescription:
    """Every describer's walk: the prompt's pictures in numbering order, then the scene as `cameras` see it now.

    Rotations are read only in scenes; one rng and one numbering run through the whole episode, so the
    listing order and the ids depend on the episode's seed alone.
    """
    rng = listing_rng(view.seed)
    ids = Numbering()
    images = [read(picture.name, picture.kind, picture.views, ids, rng, with_yaw=with_yaw and picture.kind == "scene",
                   scene_bodies=False, role=picture.role)
              for picture in prompt_order(view.prompt.pictures)]
    environment = read(ENVIRONMENT, "scene", view.observe(cameras), ids, rng, with_yaw=with_yaw, scene_bodies=True,
                       role=ARRANGEMENT)
    return EpisodeDescription(view.prompt.text, tuple(images), environment, ids.id_to_segm, ids.id_to_key)
