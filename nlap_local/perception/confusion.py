"""Which shape and texture names a describer may mistake for which (plain data derived from the vocabulary)."""

from __future__ import annotations

import math
from functools import cache

from nlap_local.sim.vocab import (
    EXTRA_TEXTURES,
    NAMED_PATTERNS,
    SHAPES,
    TEXTURES,
    TextureInfo,
    lighter_darker,
    texture_info,
)

# Shapes that look alike from the front camera at 128 x 256 (outline, size, profile); symmetric groups.
SHAPE_GROUPS: tuple[tuple[str, ...], ...] = (
    ("block", "shorter block", "small block"),
    ("letter A", "letter V", "triangle"),
    ("letter E", "letter M", "letter G", "letter R"),
    ("letter T", "cross", "L-shaped block"),
    ("flower", "star", "cross", "heart"),
    ("hexagon", "pentagon", "round", "ring"),
    ("diamond", "triangle", "star"),
    ("bowl", "pan"),
    ("frame", "square", "container", "pallet"),
    ("three-sided rectangle", "line", "frame"),
)
# Picture textures with no colour words, grouped by look.
NAMED_GROUPS: tuple[tuple[str, ...], ...] = (
    ("brick", "tiles", "granite"),
    ("granite", "plastic"),
    ("wooden", "tiger", "magma"),
    ("polka dot", "checkerboard"),
    ("rainbow", "magma"),
)
NEAREST_COLOURS = 2
TWO_COLOUR_PATTERNS = ("stripe", "polka dot")
ONE_COLOUR_PATTERNS = ("swirl", "paisley")


@cache
def confusable_shapes(name: str) -> tuple[str, ...]:
    """Shape names `name` may be mistaken for (sorted); shapes of the same role where no group has it."""
    out = {s for group in SHAPE_GROUPS if name in group for s in group} - {name}
    if not out:
        role = SHAPES[name].role
        out = {s for s, info in SHAPES.items() if info.role == role} - {name}
    return tuple(sorted(out))


def _all_textures() -> dict[str, TextureInfo]:
    return {**TEXTURES, **EXTRA_TEXTURES}


def _base_colours(info: TextureInfo) -> frozenset[str]:
    names = info.colors or ((info.name,) if info.kind == "color" else ())
    return frozenset(c.removeprefix("dark ") for c in names)


def _nearest_plain(info: TextureInfo) -> set[str]:
    plain = [t for t in _all_textures().values() if t.kind == "color" and t.dark == info.dark and t.name != info.name]
    assert info.rgb is not None
    rgb = info.rgb
    plain.sort(key=lambda t: (math.dist(rgb, t.rgb or (0, 0, 0)), t.name))
    return {t.name for t in plain[:NEAREST_COLOURS]}


def _similar_pictures(info: TextureInfo) -> set[str]:
    colours, out = _base_colours(info), set()
    for other in _all_textures().values():
        if other.kind != "image" or other.dark != info.dark or other.name == info.name:
            continue
        theirs = _base_colours(other)
        same_pattern = info.pattern in TWO_COLOUR_PATTERNS and other.pattern == info.pattern and colours & theirs
        same_colours = other.pattern != info.pattern and theirs == colours and colours
        if same_pattern or same_colours:
            out.add(other.name)
    if info.pattern in NAMED_PATTERNS and not info.colors:
        out |= {n for group in NAMED_GROUPS if info.name in group for n in group} - {info.name}
    return out


@cache
def confusable_textures(name: str) -> tuple[str, ...]:
    """Texture names `name` may be mistaken for (sorted): its light/dark partner, the nearest plain colours,
    pictures with the same pattern sharing a colour or with the same colours in another pattern."""
    info = texture_info(name)
    out = _nearest_plain(info) if info.kind == "color" else _similar_pictures(info)
    partner = lighter_darker(name)
    if partner:
        out.add(partner)
    if not out:
        out = {n for n, t in _all_textures().items() if t.kind == info.kind and n != name}
    return tuple(sorted(out))
