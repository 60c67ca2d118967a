"""Object crops for the learned describer: each segment of a front and a top view cut out, squared and resized."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlap_local.env.view import NO_SEGMENT, CameraImage

CROP = 32  # side of every crop in pixels: objects span 8-60 front-view pixels, so small ones are enlarged
MARGIN = 2  # pixels of context around the mask's bounding box
CHANNELS = 8  # front RGB + mask, top RGB + mask
SCALARS = 6  # log sizes (height, width, pixels) of the front and top masks: crops are resized, sizes are not


@dataclass(frozen=True, eq=False)
class Crops:
    """A batch of object crops: `pixels` (N, CHANNELS, CROP, CROP) uint8 and `sizes` (N, SCALARS) float32."""

    pixels: np.ndarray
    sizes: np.ndarray

    def __len__(self) -> int:
        return len(self.pixels)


def segments(image: CameraImage) -> list[int]:
    """The segmentation ids an image shows, ascending (the order scene objects are spawned and listed in)."""
    return [int(v) for v in np.unique(image.segm) if v != NO_SEGMENT]


def crop_views(front: CameraImage, top: CameraImage | None, bodies: list[int]) -> Crops:
    """The crops of `bodies` (ids of `front`); a body the top view does not show gets empty top channels."""
    pixels = np.zeros((len(bodies), CHANNELS, CROP, CROP), np.uint8)
    sizes = np.zeros((len(bodies), SCALARS), np.float32)
    for i, body in enumerate(bodies):
        for k, image in enumerate((front, top)):
            if image is None:
                continue
            cut = crop_one(image, body)
            if cut is not None:
                pixels[i, 4 * k:4 * k + 4], sizes[i, 3 * k:3 * k + 3] = cut
    return Crops(pixels, sizes)


def crop_one(image: CameraImage, body: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(4, CROP, CROP) uint8 RGB + mask of one body, bilinear from a square around its box, and its log sizes."""
    mask = image.segm == body
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return None
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    side = max(r1 - r0, c1 - c0) + 1 + 2 * MARGIN
    centre_r, centre_c = (r0 + r1) / 2, (c0 + c1) / 2
    steps = (np.arange(CROP) + 0.5) * side / CROP - side / 2
    planes = np.concatenate([image.rgb, mask[:, :, None].astype(np.uint8) * 255], axis=2).astype(np.float32)
    out = _bilinear(planes, centre_r + steps, centre_c + steps)
    h, w = r1 - r0 + 1, c1 - c0 + 1
    return (np.clip(out + 0.5, 0, 255).astype(np.uint8).transpose(2, 0, 1),
            np.log(np.array([h, w, len(rows)], np.float32)))


def _bilinear(planes: np.ndarray, rs: np.ndarray, cs: np.ndarray) -> np.ndarray:
    """planes (H, W, C) sampled at the grid rs x cs (pixel-centre coordinates); outside the image is 0."""
    height, width = planes.shape[:2]
    padded = np.pad(planes, ((1, 1), (1, 1), (0, 0)))
    r = np.clip(rs + 1, 0, height + 0.999)
    c = np.clip(cs + 1, 0, width + 0.999)
    r_lo, c_lo = np.floor(r).astype(int), np.floor(c).astype(int)
    r_hi, c_hi = np.minimum(r_lo + 1, height + 1), np.minimum(c_lo + 1, width + 1)
    fr, fc = (r - r_lo)[:, None, None], (c - c_lo)[None, :, None]
    top = padded[r_lo][:, c_lo] * (1 - fc) + padded[r_lo][:, c_hi] * fc
    bottom = padded[r_hi][:, c_lo] * (1 - fc) + padded[r_hi][:, c_hi] * fc
    out: np.ndarray = top * (1 - fr) + bottom * fr
    return out
