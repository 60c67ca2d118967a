"""Sampling steps several tasks share: a base and a dragged object, distractor pairs, into-base goals."""

from __future__ import annotations

from collections.abc import Sequence

from nlap_local.tasks.base import Draw
from nlap_local.tasks.spec import Goal, ObjectSpec, Target

DEG = 0.017453292519943295
ROT_EPS = 15 * DEG


def base_and_dragged(draw: Draw, base_texture: str | None = None, dragged_texture: str | None = None,
                     scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> tuple[ObjectSpec, ObjectSpec]:
    """A fixed base at a random pose, then a dragged object that may not spawn on or in a frame/square."""
    p = draw.pools
    base = draw.add("base", draw.choice(p.base_shapes), base_texture or draw.choice(p.base_textures), fixed=True)
    dragged = draw.add("dragged", draw.choice(p.dragged_shapes), dragged_texture or draw.choice(p.dragged_textures),
                       avoid=draw.hollow(), scale=scale)
    return base, dragged


def distractor_pair(draw: Draw, exclude_pairs: Sequence[tuple[str, str]] = (),
                    exclude_shapes: Sequence[str] = ()) -> tuple[str, str]:
    """A (shape, texture) from (dragged + base shapes) x (dragged + base textures), avoiding the given ones."""
    p = draw.pools
    shapes = [s for s in dict.fromkeys((*p.dragged_shapes, *p.base_shapes)) if s not in exclude_shapes]
    textures = list(dict.fromkeys((*p.dragged_textures, *p.base_textures)))
    while True:  # the excluded pairs are few, so this ends after a draw or two
        pair = (draw.choice(shapes), draw.choice(textures))
        if pair not in exclude_pairs:
            return pair


def add_distractor(draw: Draw, key: str, shape: str, texture: str, dragged: Sequence[ObjectSpec]) -> ObjectSpec:
    """A distractor: fixed (and not covering the dragged objects) if a base shape, else free and off hollow bases."""
    if shape in draw.pools.base_shapes:
        avoid = list(dragged) if shape in ("frame", "square") else []
        return draw.add(key, shape, texture, fixed=True, avoid=avoid)
    return draw.add(key, shape, texture, avoid=draw.hollow())


def into(obj: str, base: str, eps: float = 0.1, phase: int = 0) -> Goal:
    """Goal: `obj` within eps (xy) of `base`'s origin."""
    return Goal(obj, (Target(of=base),), eps=eps, phase=phase)
