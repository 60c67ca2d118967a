"""Pictures for checking the world by eye: contact sheets of shapes x textures and random scenes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from nlap_local.env.view import CameraImage
from nlap_local.sim.placement import sample_placement
from nlap_local.sim.prompt import PromptRenderer
from nlap_local.sim.types import SimError
from nlap_local.sim.vocab import BASE_SHAPES, DRAGGED_SHAPES, PROP_SHAPES, SHAPES, TEXTURES
from nlap_local.sim.world import World

SHEET_TEXTURES = ("red", "granite", "red and yellow stripe", "blue swirl")
LABEL_H = 14
OBJECT_ROW = {"top": 63, "front": 79}


def _crop(rgb: np.ndarray, half: int, view: str = "top") -> np.ndarray:
    # Object prompt images put the object's origin at column 128 and row 63 (top) or 79 (front, 45 deg).
    row = OBJECT_ROW[view]
    return rgb[max(row - half, 0):row + half, 128 - half:128 + half]


def _label(img: Image.Image, text: str, width: int) -> Image.Image:
    out = Image.new("RGB", (width, img.height + LABEL_H), "white")
    out.paste(img, (0, LABEL_H))
    ImageDraw.Draw(out).text((2, 1), text, fill=(0, 0, 0))
    return out


def _grid(cells: Sequence[Image.Image], columns: int) -> Image.Image:
    w, h = max(c.width for c in cells), max(c.height for c in cells)
    rows = math.ceil(len(cells) / columns)
    sheet = Image.new("RGB", (columns * w, rows * h), (255, 255, 255))
    for k, cell in enumerate(cells):
        sheet.paste(cell, ((k % columns) * w, (k // columns) * h))
    return sheet


def contact_sheet(textures: Sequence[str] = SHEET_TEXTURES, views: Sequence[str] = ("top", "top", "front", "front")
                  ) -> Image.Image:
    """Every shape (dragged, base, prop) as object prompt images: a 2 x 2 block of textures, the upper
    pair seen from the top camera, the lower pair from the front camera."""
    cells = []
    with PromptRenderer() as pr:
        for shape in (*DRAGGED_SHAPES, *BASE_SHAPES, *PROP_SHAPES):
            tiles = [Image.fromarray(_crop(pr.object_image(shape, t).images[v].rgb, 40, v))
                     for t, v in zip(textures, views, strict=True)]
            block = _grid(tiles, 2)
            cells.append(_label(block, shape, block.width))
    return _grid(cells, 6)


def texture_sheet(shape: str = "block", view: str = "front") -> Image.Image:
    """Every texture (the 82 entries plus gray) on one shape, labelled with its name."""
    cells = []
    with PromptRenderer() as pr:
        for name in (*TEXTURES, "gray"):
            tile = Image.fromarray(_crop(pr.object_image(shape, name).images[view].rgb, 24, view)).resize((96, 96))
            cells.append(_label(tile, name, 150))
    return _grid(cells, 10)


def segm_picture(image: CameraImage) -> np.ndarray:
    """Segmentation as colours (a fixed palette per id) so a person can see which pixel is which body."""
    palette = np.random.default_rng(7).integers(40, 255, size=(256, 3)).astype(np.uint8)
    palette[0], palette[1], palette[255] = (239, 239, 239), (47, 47, 47), (255, 255, 255)
    return palette[image.segm]


def random_scenes(rng: np.random.Generator, count: int, per_scene: int = 6) -> list[dict[str, CameraImage]]:
    """`count` scenes of `per_scene` objects, cycling through every dragged and base shape and every
    texture in an order drawn from `rng`; objects are placed with the sampler and left to settle."""
    shapes = list(rng.permutation([*DRAGGED_SHAPES, *BASE_SHAPES]))
    textures = list(rng.permutation(list(TEXTURES)))
    out = []
    with World() as world:
        for k in range(count):
            world.reset()
            for j in range(per_scene):
                shape = str(shapes[(k * per_scene + j) % len(shapes)])
                texture = str(textures[(k * per_scene + j) % len(textures)])
                spot = sample_placement(rng, world.occupancy(), SHAPES[shape].nominal_size)
                if spot is not None:
                    world.spawn(shape, texture, spot.pose)
            world.settle()
            out.append(world.render_views())
    return out


def write_renders(out_dir: Path, seed: int, scenes: int) -> list[Path]:
    """Write random scenes (front, top, segmentation), the shape contact sheet and the texture sheet."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimError(f"Cannot create the output folder {out_dir}: {exc.strerror}.") from None
    written = []
    for k, views in enumerate(random_scenes(np.random.default_rng(seed), scenes)):
        for view, image in views.items():
            for suffix, pixels in (("", image.rgb), ("_segm", segm_picture(image))):
                path = out_dir / f"scene{k}_{view}{suffix}.png"
                Image.fromarray(pixels).resize((512, 256), Image.Resampling.NEAREST).save(path)
                written.append(path)
    for name, sheet in (("shapes.png", contact_sheet()), ("textures.png", texture_sheet())):
        sheet.save(out_dir / name)
        written.append(out_dir / name)
    return written
