"""Synthesised look-alikes of VIMA-Bench's image textures (stripes, dots, swirls, granite, ...), cached as PNGs."""

from __future__ import annotations

import os
import tempfile
import zlib
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import numpy as np

from nlap_local.core.paths import cache_writes, nlap_home
from nlap_local.sim.vocab import color_rgb, texture_info

SIZE = 128
VERSION = "v1"  # bump when a pattern changes, so stale cached PNGs are not reused
Image = np.ndarray


def _grid() -> tuple[np.ndarray, np.ndarray]:
    y, x = np.mgrid[0:SIZE, 0:SIZE].astype(float)
    return x, y


def _rgb(name: str) -> np.ndarray:
    return np.asarray(color_rgb(name), dtype=float)


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a * (1 - t[..., None]) + b * t[..., None]


def _noise(rng: np.random.Generator, cells: int) -> np.ndarray:
    """Smooth value noise in [0, 1] that tiles: a random cells x cells grid, bilinearly upsampled."""
    grid = rng.random((cells, cells))
    x, y = _grid()
    gx, gy = x * cells / SIZE, y * cells / SIZE
    x0, y0 = np.floor(gx).astype(int), np.floor(gy).astype(int)
    fx, fy = gx - x0, gy - y0
    x1, y1 = (x0 + 1) % cells, (y0 + 1) % cells
    top = grid[y0, x0] * (1 - fx) + grid[y0, x1] * fx
    bottom = grid[y1, x0] * (1 - fx) + grid[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def _fractal(rng: np.random.Generator) -> np.ndarray:
    out = np.sum([_noise(rng, c) / k for k, c in enumerate((4, 8, 16, 32), start=1)], axis=0)
    return (out - out.min()) / (np.ptp(out) + 1e-9)


def stripe(c1: str, c2: str, rng: np.random.Generator) -> Image:
    x, y = _grid()
    t = ((x + y) // 16 % 2).astype(float)  # diagonal bands, 16 px wide
    return _mix(_rgb(c1), _rgb(c2), t)


def polka(c1: str, c2: str, rng: np.random.Generator) -> Image:
    x, y = _grid()
    period = 32.0
    row = np.floor(y / period)
    dx = (x + (row % 2) * period / 2) % period - period / 2
    dy = y % period - period / 2
    dots = (dx**2 + dy**2 <= 8.5**2).astype(float)
    return _mix(_rgb(c1), _rgb(c2), dots)


def swirl(c: str, rng: np.random.Generator) -> Image:
    x, y = _grid()
    dx, dy = x - SIZE / 2, y - SIZE / 2
    r, theta = np.hypot(dx, dy), np.arctan2(dy, dx)
    t = 0.5 + 0.5 * np.sin(r / 5.0 - 3 * theta)
    base = _rgb(c)
    return _mix(base, base * 0.35 + 255 * 0.65, t)


def paisley(c: str, rng: np.random.Generator) -> Image:
    x, y = _grid()
    base = _rgb(c)
    out = np.broadcast_to(base * 0.3 + 255 * 0.7, (SIZE, SIZE, 3)).copy()
    for cx, cy, ang in ((32, 32, 0.6), (96, 40, 2.2), (40, 96, 4.0), (100, 100, 5.3)):
        ca, sa = np.cos(ang), np.sin(ang)
        u = ((x - cx) * ca + (y - cy) * sa) / 22
        v = (-(x - cx) * sa + (y - cy) * ca) / 22
        # a teardrop: a disc whose width shrinks toward a curled tail
        body = (u**2 + (v / (0.55 + 0.45 * np.clip(1 - u, 0, 1.6) / 1.6)) ** 2) <= 1
        eye = (u + 0.2) ** 2 + v**2 <= 0.12
        out[body] = base
        out[eye] = base * 0.3 + 255 * 0.7
    return out


def _brick(rng: np.random.Generator) -> Image:
    x, y = _grid()
    row = y // 16
    xs = (x + (row % 2) * 16) % 32
    mortar = (y % 16 < 2) | (xs < 2)
    tone = _noise(rng, 8)
    out = _mix(np.array([150.0, 60, 40]), np.array([185.0, 85, 60]), tone)
    out[mortar] = (200, 195, 185)
    return out


def _tiles(rng: np.random.Generator) -> Image:
    x, y = _grid()
    grout = (x % 32 < 2) | (y % 32 < 2)
    out = _mix(np.array([225.0, 225, 215]), np.array([205.0, 210, 205]), _noise(rng, 4))
    out[grout] = (120, 120, 120)
    return out


def _wooden(rng: np.random.Generator) -> Image:
    x, y = _grid()
    grain = 0.5 + 0.5 * np.sin(x / 3.0 + 6 * _fractal(rng) + 0.02 * y)
    return _mix(np.array([222.0, 184, 135]), np.array([181.0, 136, 90]), grain**3)


def _granite(rng: np.random.Generator) -> Image:
    speck = rng.random((SIZE, SIZE))
    out = _mix(np.array([150.0, 145, 140]), np.array([205.0, 200, 195]), _fractal(rng))
    out[speck > 0.85] = (60, 55, 55)
    out[speck < 0.06] = (235, 230, 225)
    out[(speck > 0.5) & (speck < 0.53)] = (160, 110, 100)
    return out


def _plastic(rng: np.random.Generator) -> Image:
    x, y = _grid()
    shine = np.exp(-(((x - 40) ** 2 + (y - 40) ** 2) / 900.0))
    return _mix(np.array([40.0, 150, 200]) * (0.9 + 0.1 * _noise(rng, 4))[..., None], np.full(3, 255.0), 0.6 * shine)


def _polka_generic(rng: np.random.Generator) -> Image:
    out = polka("red", "red", rng)
    out[:] = (250, 250, 245)
    x, y = _grid()
    period = 32.0
    row = np.floor(y / period)
    dx = (x + (row % 2) * period / 2) % period - period / 2
    dy = y % period - period / 2
    out[dx**2 + dy**2 <= 7.5**2] = (25, 25, 30)
    return out


def _checkerboard(rng: np.random.Generator) -> Image:
    x, y = _grid()
    t = ((x // 16 + y // 16) % 2).astype(float)
    return _mix(np.full(3, 20.0), np.full(3, 240.0), t)


def _tiger(rng: np.random.Generator) -> Image:
    x, y = _grid()
    wave = np.sin(x / 5.0 + 4 * np.sin(y / 17.0) + 3 * _fractal(rng))
    out = np.broadcast_to(np.array([235.0, 130, 30]), (SIZE, SIZE, 3)).copy()
    out[wave > 0.55] = (20, 15, 10)
    return out


def _magma(rng: np.random.Generator) -> Image:
    n = _fractal(rng)
    cracks = np.clip(1 - np.abs(n - 0.5) * 8, 0, 1)
    dark = _mix(np.array([40.0, 10, 5]), np.array([90.0, 20, 10]), n)
    return _mix(dark, np.array([255.0, 190, 40]), cracks)


def _rainbow(rng: np.random.Generator) -> Image:
    import colorsys

    x, _ = _grid()
    hues = (x[0] / SIZE) * 0.8
    row = np.array([colorsys.hsv_to_rgb(h, 0.75, 1.0) for h in hues]) * 255
    return np.broadcast_to(row[None], (SIZE, SIZE, 3)).copy()


NAMED: dict[str, Callable[[np.random.Generator], Image]] = {
    "brick": _brick, "tiles": _tiles, "wooden": _wooden, "granite": _granite, "plastic": _plastic,
    "polka dot": _polka_generic, "checkerboard": _checkerboard, "tiger": _tiger, "magma": _magma,
    "rainbow": _rainbow,
}


@lru_cache(maxsize=128)
def texture_image(name: str) -> Image:
    """The (128, 128, 3) uint8 picture of an image texture; the same name always gives the same pixels."""
    info = texture_info(name)
    if info.kind != "image" or info.pattern is None:
        raise ValueError(f"{name!r} is a plain colour, not an image texture")
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # fixed per name: textures never vary by seed
    if info.pattern == "stripe":
        img = stripe(info.colors[0], info.colors[1], rng)
    elif info.pattern == "polka dot" and info.colors:
        img = polka(info.colors[0], info.colors[1], rng)
    elif info.pattern == "swirl":
        img = swirl(info.colors[0], rng)
    elif info.pattern == "paisley":
        img = paisley(info.colors[0], rng)
    else:
        img = NAMED[info.pattern](rng)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    out.setflags(write=False)
    return out


def texture_dir() -> Path:
    """Where the PNGs are cached (under $NLAP_HOME)."""
    return nlap_home() / "sim" / f"textures-{VERSION}"


def texture_path(name: str) -> Path:
    """The cached PNG of an image texture, written on first use (atomically, so parallel runs are safe)."""
    from PIL import Image as PILImage

    slug = name.replace(" ", "_")
    path = texture_dir() / f"{slug}.png"
    if not path.exists():
        with cache_writes("a texture image"):
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".png.tmp")
            os.close(fd)
            try:
                PILImage.fromarray(texture_image(name)).save(tmp, format="PNG")
                os.replace(tmp, path)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
    return path
