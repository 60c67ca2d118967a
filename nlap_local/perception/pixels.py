"""The pixels describer: objects found in RGB alone against the empty table's known look, then read by the learned CNN."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nlap_local.env.view import ARRANGEMENT, FRONT_VIEW, NO_SEGMENT, OBJECT, TOP_VIEW, CameraImage
from nlap_local.perception.base import DescriberError
from nlap_local.perception.crops import CHANNELS, CROP, SCALARS, Crops, crop_one
from nlap_local.perception.description import EpisodeDescription, ImageDescription, ObjectDescription
from nlap_local.perception.segments import Numbering, describe_pictures, listing_order, mask_of

if TYPE_CHECKING:
    from nlap_local.env.view import EpisodeView

BACKGROUNDS = Path(__file__).resolve().parent / "weights"  # background-<bench>-<view>.png, from `fit-background`
OBJECT_BACKDROP = (255, 255, 255)  # a prompt's single-object picture shows its object alone on white, as VIMA's do
TOP_MATCH_PIXELS = 6.0  # a front object with no top pixels under it takes the top object this near its projection


@dataclass(frozen=True)
class Pixels:
    """Finds objects without the renderer's segmentation: a pixel whose colour differs from the empty table's
    (a per-camera picture of the empty workspace; white behind a single-object picture) by more than
    `threshold` in a channel is an object's,
    4-connected pixels are one object, and pieces under `min_pixels` are noise. Each front-view object is
    paired with the top-view object under it (through the cameras' table plane) and read by the learned
    describer's CNN; pieces it reads as no object are left out. Merged neighbours and objects coloured like
    the table are this describer's own errors, which `nlap bench describers` counts.

    The text never reads segmentation; `id_to_segm`, the side map only the benchmark's audit reads, names the
    body under most of each found object's pixels."""

    threshold: int = 24
    min_pixels: int = 6
    rotation: bool | None = None

    def __post_init__(self) -> None:
        if not 0 < self.threshold < 255:
            raise DescriberError(f"Option 'threshold' of the 'pixels' describer must be in 1-254, not {self.threshold}.")
        if self.min_pixels < 1:
            raise DescriberError(f"Option 'min_pixels' of the 'pixels' describer must be >= 1, not {self.min_pixels}.")

    @property
    def needs_privileged(self) -> bool:
        return False

    def provenance(self) -> dict[str, object]:
        """The CNN's weights and the empty-table pictures, by sha256: records name what found and read them."""
        import hashlib

        from nlap_local.perception.learned import Learned

        pictures = {path.name: hashlib.sha256(path.read_bytes()).hexdigest()[:16]
                    for path in sorted(BACKGROUNDS.glob("background-*.png"))}
        return {**Learned().provenance(), "backgrounds": pictures}

    def describe(self, view: EpisodeView, seed: int, privileged: object = None) -> EpisodeDescription:
        """`seed` and `privileged` are unused: the listing order comes from the episode's seed, all else from RGB."""
        from nlap_local.perception.learned import WEIGHTS, network

        reader = network(str(WEIGHTS))

        def read(name: str, kind: str, views: Mapping[str, CameraImage], ids: Numbering, rng: np.random.Generator,
                 *, with_yaw: bool, scene_bodies: bool, role: str) -> ImageDescription:
            front_image = views[FRONT_VIEW]
            front = objects_in(front_image.rgb, backdrop(view.bench, FRONT_VIEW, kind, front_image.rgb.shape),
                               self.threshold, self.min_pixels)
            top_image = views.get(TOP_VIEW)
            top = None if top_image is None else objects_in(
                top_image.rgb, backdrop(view.bench, TOP_VIEW, kind, top_image.rgb.shape), self.threshold,
                self.min_pixels)
            return read_found(reader, name, kind, views[FRONT_VIEW], top_image, front, top, ids, rng, with_yaw,
                              scene_bodies=scene_bodies, role=role)

        with_yaw = view.facts.rotates if self.rotation is None else self.rotation
        return describe_pictures(view, read, with_yaw=with_yaw, cameras=(FRONT_VIEW, TOP_VIEW))


def objects_in(rgb: np.ndarray, empty: np.ndarray, threshold: int, min_pixels: int) -> np.ndarray:
    """(H, W) int32 labels 1..n of the objects of a picture (0: the empty table), numbered in raster order."""
    if rgb.shape != empty.shape:
        raise DescriberError(f"The 'pixels' describer's empty-table picture is {empty.shape[1]} x {empty.shape[0]}, "
                             f"the picture {rgb.shape[1]} x {rgb.shape[0]}.")
    differs = np.abs(rgb.astype(np.int16) - empty.astype(np.int16)).max(axis=2) > threshold
    labels = components(differs)
    counts = np.bincount(labels.ravel())
    keep = np.flatnonzero(counts >= min_pixels)
    keep = keep[keep > 0]
    renumber = np.zeros(len(counts), np.int32)
    renumber[keep] = np.arange(1, len(keep) + 1)  # labels are raster-order roots already, so order is kept
    return renumber[labels]


def components(mask: np.ndarray) -> np.ndarray:
    """4-connected components of a boolean image: each pixel labelled 1 + the raster index of its component's
    first pixel (0 off the mask); min-label propagation with pointer jumping, in numpy."""
    height, width = mask.shape
    big = height * width + 1
    labels = np.where(mask, np.arange(1, height * width + 1).reshape(height, width), big)
    while True:
        low = labels.copy()
        np.minimum(low[1:], labels[:-1], out=low[1:])
        np.minimum(low[:-1], labels[1:], out=low[:-1])
        np.minimum(low[:, 1:], labels[:, :-1], out=low[:, 1:])
        np.minimum(low[:, :-1], labels[:, 1:], out=low[:, :-1])
        low = np.where(mask, low, big)
        flat = np.append(low.ravel(), big)
        for _ in range(4):  # pointer jumping: follow each label to its own label
            low = np.where(mask, flat[np.minimum(low, big) - 1], big)
            flat = np.append(low.ravel(), big)
        if np.array_equal(low, labels):
            return np.where(mask, labels, 0).astype(np.int32)
        labels = low


def top_partners(front: np.ndarray, top: np.ndarray) -> dict[int, int]:
    """Front object -> the top object under it: most of its pixels carried through the table plane into the top
    view, else the nearest top object within TOP_MATCH_PIXELS of its carried centre."""
    from nlap_local.sim.camera import FRONT, TOP

    out: dict[int, int] = {}
    centres = {int(k): np.argwhere(top == k).mean(axis=0) for k in np.unique(top) if k}
    for k in (int(v) for v in np.unique(front) if v):
        pixels = np.argwhere(front == k).astype(float)
        carried = TOP.project(FRONT.pixel_to_plane(pixels))
        rows = np.clip(np.round(carried[:, 0]).astype(int), 0, top.shape[0] - 1)
        cols = np.clip(np.round(carried[:, 1]).astype(int), 0, top.shape[1] - 1)
        under = top[rows, cols]
        under = under[under > 0]
        if len(under):
            out[k] = int(np.bincount(under).argmax())
            continue
        centre = carried.mean(axis=0)
        near = sorted((float(np.hypot(*(c - centre))), j) for j, c in centres.items())
        if near and near[0][0] <= TOP_MATCH_PIXELS:
            out[k] = near[0][1]
    return out


def crops_of(front: CameraImage, top: CameraImage | None, front_labels: np.ndarray, top_labels: np.ndarray | None,
             bodies: list[int]) -> Crops:
    """The CNN's crops of the found objects: front pixels with the found mask, top pixels with its partner's."""
    partners = top_partners(front_labels, top_labels) if top is not None and top_labels is not None else {}
    pixels = np.zeros((len(bodies), CHANNELS, CROP, CROP), np.uint8)
    sizes = np.zeros((len(bodies), SCALARS), np.float32)
    for i, body in enumerate(bodies):
        cut = crop_one(CameraImage(FRONT_VIEW, front.rgb, np.where(front_labels == body, 1, 0).astype(np.uint8)), 1)
        if cut is not None:
            pixels[i, :4], sizes[i, :3] = cut
        if top is not None and top_labels is not None and body in partners:
            top_mask = np.where(top_labels == partners[body], 1, 0).astype(np.uint8)
            cut = crop_one(CameraImage(TOP_VIEW, top.rgb, top_mask), 1)
            if cut is not None:
                pixels[i, 4:], sizes[i, 3:] = cut
    return Crops(pixels, sizes)


def read_found(reader: Any, name: str, kind: str, front: CameraImage, top: CameraImage | None, front_labels: np.ndarray,
               top_labels: np.ndarray | None, ids: Numbering, rng: np.random.Generator, with_yaw: bool, *,
               scene_bodies: bool, role: str = ARRANGEMENT) -> ImageDescription:
    """One picture's found objects read by the network and listed as ground truth lists them (scenes shuffled)."""
    from nlap_local.perception.learned_net import BACKGROUND, read

    model, shapes, textures = reader
    bodies = [int(v) for v in np.unique(front_labels) if v]
    readings = read(model, shapes, textures, crops_of(front, top, front_labels, top_labels, bodies))
    found = [(body, r) for body, r in zip(bodies, readings, strict=True) if r.shape != BACKGROUND]
    segm = np.where(front_labels > 0, front_labels, 0).astype(np.int32)
    objects = []
    for index in listing_order(kind, len(found), rng):
        body, reading = found[index]
        mask = mask_of(segm, body)
        assert mask is not None  # every body comes from these labels
        obj_id = ids.take(None, audit_body(front.segm, front_labels == body) if scene_bodies else None)
        objects.append(ObjectDescription(obj_id, reading.shape, reading.texture,
                                         mask.position if kind == "scene" else None, mask.size,
                                         reading.rotation if with_yaw else None))
    return ImageDescription(name, kind, tuple(objects), role)


def audit_body(segm: np.ndarray, found: np.ndarray) -> int:
    """The rendered body under most of a found object's pixels: for the benchmark's audit only, never the text."""
    under = segm[found]
    under = under[under != NO_SEGMENT]
    return int(np.bincount(under).argmax()) if len(under) else NO_SEGMENT


def backdrop(bench: str, camera: str, kind: str, shape: tuple[int, ...]) -> np.ndarray:
    """What a picture of `kind` shows where no object is: white for single-object pictures, else the empty table."""
    if kind == OBJECT:
        return np.broadcast_to(np.array(OBJECT_BACKDROP, np.uint8), shape)
    return background(bench, camera)


@cache
def background(bench: str, camera: str) -> np.ndarray:
    """The empty table as `camera` sees it on `bench` (H, W, 3) uint8, shipped as a PNG."""
    from PIL import Image

    path = BACKGROUNDS / f"background-{bench}-{camera}.png"
    if not path.is_file():
        raise DescriberError(f"The 'pixels' describer has no empty-table picture for the {bench!r} bench ({path}).",
                             hint=f"Make it with `nlap describers fit-background --bench {bench}`.")
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB")).copy()
