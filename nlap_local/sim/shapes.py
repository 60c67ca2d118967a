"""Recipes for every shape of spec section 3 as convex pieces: kit outlines, boxes, bases and sweep props."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np

from nlap_local.sim import geometry as g
from nlap_local.sim.vocab import SHAPES

Poly = Sequence[Sequence[float]] | np.ndarray


def _rect(x0: float, x1: float, y0: float, y1: float) -> Poly:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


# Kit outlines in mesh units (20 x 20 footprint, x right, y up), each a list of convex polygons.
def _letter_a() -> list[Poly]:
    return [[(-8.3, -9.5), (-4.6, -9.5), (1.1, 9.5), (-2.2, 9.5)],
            [(4.6, -9.5), (8.3, -9.5), (2.2, 9.5), (-1.1, 9.5)],
            _rect(-4.4, 4.4, -4.2, -1.0)]


def _letter_e() -> list[Poly]:
    return [_rect(-5.35, -1.75, -9.5, 9.5), _rect(-5.35, 5.35, 5.9, 9.5), _rect(-5.35, 4.3, -1.6, 1.6),
            _rect(-5.35, 5.35, -9.5, -5.9)]


def _letter_g() -> list[Poly]:
    arc = g.annulus_sectors(7.55 - 3.6, 7.55, 16, np.radians(40), np.radians(360), ry_scale=9.5 / 7.55)
    return [*arc, _rect(0.5, 7.55, -1.2, 2.0), _rect(3.95, 7.55, -4.5, 2.0)]


def _letter_m() -> list[Poly]:
    return [_rect(-9.0, -5.6, -9.5, 9.5), _rect(5.6, 9.0, -9.5, 9.5),
            [(-9.0, 9.5), (-5.2, 9.5), (1.7, -3.5), (-1.7, -3.5)],
            [(-1.7, -3.5), (1.7, -3.5), (9.0, 9.5), (5.2, 9.5)]]


def _letter_r() -> list[Poly]:
    bowl = g.annulus_sectors(1.5, 5.0, 6, -np.pi / 2, np.pi / 2, center=(1.5, 4.5))
    return [_rect(-6.75, -3.15, -9.5, 9.5), _rect(-6.75, 1.6, 6.0, 9.5), _rect(-6.75, 1.6, -0.5, 3.0), *bowl,
            [(2.8, -9.5), (6.75, -9.5), (2.3, -0.5), (-1.5, -0.5)]]


def _letter_t() -> list[Poly]:
    # Spec 3.2 / quirk 15: the T's top bar lies along mesh +x, a quarter turn from the other letters.
    return [_rect(4, 10, -10, 10), _rect(-10, 4, -3, 3)]


def _letter_v() -> list[Poly]:
    return [[(-2.0, -9.5), (1.0, -9.5), (-4.1, 9.5), (-7.85, 9.5)],
            [(-1.0, -9.5), (2.0, -9.5), (7.85, 9.5), (4.1, 9.5)]]


def _heart() -> list[Poly]:
    r, cx, cy, tip = 5.0, 4.6, 3.6, (0.0, -9.0)
    right, left = g.tangent_point(tip, (cx, cy), r, +1), g.tangent_point(tip, (-cx, cy), r, -1)
    body = [tip, tuple(right), (cx, cy), (-cx, cy), tuple(left)]
    return [g.regular_polygon(r, 24, center=(cx, cy)), g.regular_polygon(r, 24, center=(-cx, cy)), body]


def _star() -> list[Poly]:
    tips, inner = g.regular_polygon(10.5, 5), g.regular_polygon(5.0, 5, phase=np.pi / 5)
    return [inner, *([tips[k], inner[k], inner[k - 1]] for k in range(5))]


KIT_OUTLINES: dict[str, Callable[[], Sequence[Poly]]] = {
    "letter A": _letter_a, "letter E": _letter_e, "letter G": _letter_g, "letter M": _letter_m,
    "letter R": _letter_r, "letter T": _letter_t, "letter V": _letter_v,
    "cross": lambda: [_rect(-5, 5, -10, 10), _rect(-10, 10, -5, 5)],
    "diamond": lambda: [[(12.5, 0), (0, 10), (-12.5, 0), (0, -10)]],
    "triangle": lambda: [[(-10, 10), (10, 10), (0, -10)]],
    "flower": lambda: [g.regular_polygon(5.0, 24, center=c) for c in ((5, 0), (0, 5), (-5, 0), (0, -5))],
    "heart": _heart,
    "hexagon": lambda: [g.regular_polygon(10.0, 6, phase=np.pi / 2)],
    "pentagon": lambda: [[(-5.89, 9.06), (5.89, 9.06), (9.53, -2.14), (0, -9.06), (-9.53, -2.14)]],
    "star": _star,
    "L-shaped block": lambda: [_rect(-10, 10, -10, -4), _rect(-10, -4, -4, 10)],
    "ring": lambda: g.annulus_sectors(4.23, 10.0, 24),
    "round": lambda: [g.regular_polygon(10.0, 32)],
}


def _kit_pieces(name: str) -> list[g.Piece]:
    f = SHAPES[name].kit_factor or 1.8
    unit, height = 0.003 * f, 20 * 0.001 * f / 1.1  # spec 3.1 kit scale rule
    return [g.prism(np.asarray(poly, float) * unit, 0.0, height) for poly in KIT_OUTLINES[name]()]


def _bowl() -> list[g.Piece]:
    cx, cy = SHAPES["bowl"].visual_center  # (0, 0): see the bowl entry in vocab for why not quirk 5
    floor = g.prism(g.regular_polygon(0.056, 24, center=(cx, cy)), 0.0, 0.006)
    walls = g.frustum_sectors([0.0, 0.025, 0.05, 0.069], [0.05, 0.072, 0.087, 0.094], 0.006, 24, center=(cx, cy))
    return [floor, *walls]


def _frame() -> list[g.Piece]:
    s, w, h = 0.09, 0.009, 0.0015
    return [g.box((0, s - w / 2, h / 2), (2 * s, w, h)), g.box((0, -s + w / 2, h / 2), (2 * s, w, h)),
            g.box((s - w / 2, 0, h / 2), (w, 2 * s - 2 * w, h)), g.box((-s + w / 2, 0, h / 2), (w, 2 * s - 2 * w, h))]


def _container(size: Sequence[float]) -> list[g.Piece]:
    sx, sy = size[0], size[1]
    t, inner = 0.002, 0.05 / 1.1
    h = inner + t
    z0 = -h / 2  # centred on its origin, so spawning at z = nominal/2 leaves it on the table
    return [g.box((0, 0, z0 + t / 2), (sx, sy, t)),
            g.box((0, sy / 2 - t / 2, z0 + h / 2), (sx, t, h)), g.box((0, -sy / 2 + t / 2, z0 + h / 2), (sx, t, h)),
            g.box((sx / 2 - t / 2, 0, z0 + h / 2), (t, sy - 2 * t, h)),
            g.box((-sx / 2 + t / 2, 0, z0 + h / 2), (t, sy - 2 * t, h))]


def _square() -> list[g.Piece]:
    length, width, th = 0.2, 0.04, 0.001
    return [g.box((0, 0.1, 0), (length, width, th)), g.box((0, -0.1, 0), (length, width, th)),
            g.box((0.1, 0, 0), (width, length, th)), g.box((-0.1, 0, 0), (width, length, th))]


def _pallet() -> list[g.Piece]:
    slats = [g.box((x, 0, 0.009), (0.03, 0.175, 0.008)) for x in np.linspace(-0.09, 0.09, 5)]
    bearers = [g.box((0, y, -0.004), (0.21, 0.025, 0.018)) for y in (-0.075, 0.0, 0.075)]
    return slats + bearers


def _pan() -> list[g.Piece]:
    floor = g.prism(g.regular_polygon(0.08, 24), -0.014, -0.009)
    walls = g.frustum_sectors([-0.014, 0.02], [0.074, 0.078], 0.006, 24)
    handle = g.Piece(np.array([(0.08, -0.012, 0.004), (0.08, 0.012, 0.004), (0.08, 0.012, 0.014), (0.08, -0.012, 0.014)]),
                     np.array([(0.208, -0.014, 0.018), (0.208, 0.014, 0.018), (0.208, 0.014, 0.028),
                               (0.208, -0.014, 0.028)]))
    return [floor, *walls, handle]


def _three_sided(size: Sequence[float]) -> list[g.Piece]:
    # Spec 3.1 as written: the closed bar spans y_size along x at y = -x_size/2; the sides span x_size along y.
    sx, sy, w, th = size[0], size[1], 0.04, 0.001
    return [g.box((0, -sx / 2, 0), (sy, w, th)), g.box((sy / 2, 0, 0), (w, sx, th)), g.box((-sy / 2, 0, 0), (w, sx, th))]


def _pieces(name: str, size: tuple[float, float, float]) -> list[g.Piece]:
    info = SHAPES[name]
    if info.family == "kit":
        return _kit_pieces(name)
    if info.family == "box":
        return [g.box((0, 0, 0), size)]
    fixed_recipes: dict[str, Callable[[], list[g.Piece]]] = {
        "bowl": _bowl, "frame": _frame, "square": _square, "pallet": _pallet, "pan": _pan}
    if name in fixed_recipes:
        return fixed_recipes[name]()
    if name == "container":
        return _container(size)
    if name == "three-sided rectangle":
        return _three_sided(size)
    if name == "line":
        return [g.box((0, 0, 0), (size[0], size[1], 0.001))]
    raise KeyError(name)


@lru_cache(maxsize=256)
def shape_geometry(name: str, size: tuple[float, float, float] | None = None,
                   scale: tuple[float, float, float] = (1.0, 1.0, 1.0), fixed: bool | None = None) -> g.Geometry:
    """The geometry of a shape in its body frame. `size` matters only for boxes, containers and props
    (the rest have fixed geometry, spec 3.1); `scale` stretches any shape per axis.

    A free body (`fixed` False; default: the shape's role) collides as the convex hull of its whole shape,
    as in the original (spec 1.5): a probe in a ring's hole or between a letter's strokes lands on the hull.
    A fixed base collides as its convex pieces, so bowls, frames and containers stay hollow (quirk 6's fix).
    """
    if name not in SHAPES:
        raise KeyError(name)
    info = SHAPES[name]
    pieces = _pieces(name, size or info.nominal_size)
    if scale != (1.0, 1.0, 1.0):
        pieces = g.scaled(pieces, scale)
    is_fixed = info.fixed if fixed is None else fixed
    return g.build(pieces, collides=info.collides, convex=not is_fixed)
