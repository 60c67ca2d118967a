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
    cut = _square(image, body, CROP)
    if cut is None:
        return None
    out, extent = cut
    return (np.clip(out + 0.5, 0, 255).astype(np.uint8).transpose(2, 0, 1), np.log(np.array(extent, np.float32)))


def _square(image: CameraImage, body: int, side: int) -> tuple[np.ndarray, tuple[int, int, int]] | None:
    """(side, side, 4) float RGB + mask (0-255) of one body sampled from a square around its box with MARGIN
    pixels of context, and the box's height, width and pixel count; None when the body is not in the image."""
    mask = image.segm == body
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return None
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    square = max(r1 - r0, c1 - c0) + 1 + 2 * MARGIN
    steps = (np.arange(side) + 0.5) * square / side - square / 2
    planes = np.concatenate([image.rgb, mask[:, :, None].astype(np.uint8) * 255], axis=2).astype(np.float32)
    out = _bilinear(planes, (r0 + r1) / 2 + steps, (c0 + c1) / 2 + steps)
    return out, (int(r1 - r0 + 1), int(c1 - c0 + 1), len(rows))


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


def object_picture(image: CameraImage, body: int, side: int, *, cutout: bool = True) -> np.ndarray | None:
    """(side, side, 3) uint8 RGB of one body from a square around its box, for a model that reads pictures;
    with `cutout` what lies outside the body's mask is white, so neighbours are not read as the object."""
    cut = _square(image, body, side)
    if cut is None:
        return None
    out = cut[0]
    rgb = np.where(out[:, :, 3:] >= 128, out[:, :, :3], 255.0) if cutout else out[:, :, :3]
    return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)
