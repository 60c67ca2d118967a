"""Procedural geometry in plain numpy: convex pieces (lofts between two rings) -> render mesh + collision hulls."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class Piece:
    """A convex solid spanned by two rings of the same vertex count (bottom and top, any orientation)."""

    ring0: Array  # (N, 3)
    ring1: Array  # (N, 3)

    def points(self) -> Array:
        return np.concatenate([self.ring0, self.ring1])


@dataclass(frozen=True, eq=False)
class Geometry:
    """One shape in its body frame: a flat-shaded triangle mesh with UVs for drawing, the groups of convex
    pieces PyBullet collides with (one convex hull per group; none for visual-only props) and the pieces'
    2-D footprints for placement."""

    vertices: Array  # (V, 3)
    normals: Array  # (V, 3)
    uvs: Array  # (V, 2)
    indices: Array  # (3T,)
    collision_groups: tuple[tuple[Piece, ...], ...]
    footprints: tuple[Array, ...]

    @property
    def hulls(self) -> tuple[Array, ...]:
        """The points of each convex collision shape (PyBullet collides with their convex hulls)."""
        return tuple(np.concatenate([p.points() for p in group]) for group in self.collision_groups)

    @property
    def collision_footprints(self) -> tuple[Array, ...]:
        """The 2-D outline (convex, counter-clockwise) of each collision shape seen from above."""
        return tuple(_hull2d(points[:, :2]) for points in self.hulls)

    @property
    def bounds(self) -> tuple[Array, Array]:
        """(min corner, max corner) of the mesh in the body frame."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


def polygon_area(poly: Array) -> float:
    """Signed area (positive for counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def ccw(poly: Sequence[Sequence[float]] | Array) -> Array:
    """The polygon as a float array, counter-clockwise."""
    arr = np.asarray(poly, dtype=float)
    return arr if polygon_area(arr) >= 0 else arr[::-1].copy()


def prism(poly: Sequence[Sequence[float]] | Array, z0: float, z1: float) -> Piece:
    """A convex polygon extruded from z0 to z1."""
    p = ccw(poly)
    return Piece(np.column_stack([p, np.full(len(p), z0)]), np.column_stack([p, np.full(len(p), z1)]))


def box(center: Sequence[float], size: Sequence[float]) -> Piece:
    """An axis-aligned box."""
    cx, cy, cz = center
    hx, hy, hz = (s / 2 for s in size)
    rect = [(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)]
    return prism(rect, cz - hz, cz + hz)


def regular_polygon(radius: float, n: int, phase: float = 0.0, center: Sequence[float] = (0.0, 0.0)) -> Array:
    """n vertices on a circle, the first at angle `phase`."""
    t = phase + np.arange(n) * 2 * np.pi / n
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])


def annulus_sectors(r_in: float, r_out: float, n: int, t0: float = 0.0, t1: float = 2 * np.pi,
                    center: Sequence[float] = (0.0, 0.0), ry_scale: float = 1.0) -> list[Array]:
    """An annulus (or an arc of it) cut into n convex quads; `ry_scale` stretches it into an ellipse."""
    ts = np.linspace(t0, t1, n + 1)
    quads = []
    for a, b in itertools.pairwise(ts):
        pts = [(r_in, a), (r_out, a), (r_out, b), (r_in, b)]
        quads.append(np.array([(center[0] + r * np.cos(t), center[1] + ry_scale * r * np.sin(t)) for r, t in pts]))
    return quads


def frustum_sectors(z_levels: Sequence[float], r_inner: Sequence[float], thickness: float, n: int,
                    center: Sequence[float] = (0.0, 0.0)) -> list[Piece]:
    """A revolved wall (bowl, pan): between consecutive z levels, n sector pieces of the given thickness."""
    pieces = []
    ts = np.linspace(0, 2 * np.pi, n + 1)
    for k in range(len(z_levels) - 1):
        for a, b in itertools.pairwise(ts):
            rings = []
            for z, r in ((z_levels[k], r_inner[k]), (z_levels[k + 1], r_inner[k + 1])):
                corners = ((r, a), (r + thickness, a), (r + thickness, b), (r, b))
                rings.append(np.array([(center[0] + rr * np.cos(t), center[1] + rr * np.sin(t), z)
                                       for rr, t in corners]))
            pieces.append(Piece(rings[0], rings[1]))
    return pieces


def _hull2d(points: Array) -> Array:
    """Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise."""
    pts = sorted({(round(float(x), 9), round(float(y), 9)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts, dtype=float)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=float)


class _MeshBuilder:
    """Accumulates flat-shaded faces; every face gets its own vertices so normals stay sharp."""

    def __init__(self, uv_scale: float) -> None:
        self.uv_scale = uv_scale
        self.v: list[Array] = []
        self.n: list[Array] = []
        self.uv: list[Array] = []
        self.count = 0
        self.idx: list[int] = []

    def face(self, pts: Array, centroid: Array, uv: Array) -> None:
        normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
        if np.linalg.norm(normal) < 1e-12:
            return
        # Pieces are convex, so "away from the centroid" is outward; fix the winding to match.
        if np.dot(normal, pts.mean(axis=0) - centroid) < 0:
            pts, uv, normal = pts[::-1], uv[::-1], -normal
        normal = normal / np.linalg.norm(normal)
        base = self.count
        self.v.append(pts)
        self.n.append(np.repeat(normal[None], len(pts), axis=0))
        self.uv.append(uv)
        self.count += len(pts)
        for i in range(1, len(pts) - 1):
            self.idx += [base, base + i, base + i + 1]

    def piece(self, piece: Piece) -> None:
        centroid = piece.points().mean(axis=0)
        s = self.uv_scale
        for ring in (piece.ring0, piece.ring1):
            self.face(ring, centroid, ring[:, :2] / s + 0.5)
        n = len(piece.ring0)
        for i in range(n):
            j = (i + 1) % n
            quad = np.array([piece.ring0[i], piece.ring0[j], piece.ring1[j], piece.ring1[i]])
            along = np.linalg.norm(quad[1, :2] - quad[0, :2])
            start = float(np.sum(quad[0, :2])) / s
            uv = np.array([[start, quad[0, 2] / s], [start + along / s, quad[1, 2] / s],
                           [start + along / s, quad[2, 2] / s], [start, quad[3, 2] / s]])
            self.face(quad, centroid, uv)


def build(pieces: Sequence[Piece], *, collides: bool = True, convex: bool = False,
          extra_visual: Sequence[Piece] = ()) -> Geometry:
    """Turn convex pieces into a Geometry: all pieces are drawn. The body collides as a compound of the
    pieces, as one convex hull of all of them (`convex=True`), or not at all (`collides=False`)."""
    all_pieces = [*pieces, *extra_visual]
    pts = np.concatenate([p.points() for p in all_pieces])
    extent = float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 1e-3))
    mb = _MeshBuilder(extent)
    for piece in all_pieces:
        mb.piece(piece)
    arrays = [np.concatenate(mb.v), np.concatenate(mb.n), np.concatenate(mb.uv), np.asarray(mb.idx, dtype=np.int32)]
    groups: tuple[tuple[Piece, ...], ...] = ()
    if collides:
        groups = (tuple(pieces),) if convex else tuple((p,) for p in pieces)
    footprints = tuple(_hull2d(p.points()[:, :2]) for p in pieces)
    for arr in [*arrays, *footprints]:
        arr.setflags(write=False)
    return Geometry(arrays[0], arrays[1], arrays[2], arrays[3], groups, footprints)


def scaled(pieces: Sequence[Piece], scale: Sequence[float]) -> list[Piece]:
    """The pieces stretched per axis (novel_adj's scaling, the prompt's x7 tiny block)."""
    s = np.asarray(scale, dtype=float)
    return [Piece(p.ring0 * s, p.ring1 * s) for p in pieces]


def translated(pieces: Sequence[Piece], offset: Sequence[float]) -> list[Piece]:
    """The pieces moved by a constant offset."""
    o = np.asarray(offset, dtype=float)
    return [Piece(p.ring0 + o, p.ring1 + o) for p in pieces]


def tangent_point(tip: Sequence[float], center: Sequence[float], radius: float, side: int) -> Array:
    """Where a line from `tip` touches the circle; side +1 / -1 picks the larger / smaller x."""
    t, c = np.asarray(tip, float), np.asarray(center, float)
    d = c - t
    dist = float(np.linalg.norm(d))
    alpha = np.arcsin(radius / dist)
    candidates = []
    for sgn in (1, -1):
        rot = np.array([[np.cos(sgn * alpha), -np.sin(sgn * alpha)], [np.sin(sgn * alpha), np.cos(sgn * alpha)]])
        candidates.append(t + rot @ (d / dist) * np.sqrt(dist**2 - radius**2))
    return max(candidates, key=lambda p: side * p[0])
