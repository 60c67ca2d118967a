"""Shape and texture vocabularies of VIMA-Bench as plain data (no PyBullet): names, roles, sizes, colours."""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass

# Workspace and action bounds (spec 1.1, 1.4): shared by placement, primitives and failure checks.
WORKSPACE_LOW = (0.25, -0.5, 0.0)
WORKSPACE_HIGH = (0.75, 0.5, 0.3)
ACTION_LOW = (0.25, -0.5)
ACTION_HIGH = (0.75, 0.5)
HEIGHTMAP_PIXEL = 0.003125

Range = tuple[float, float]


@dataclass(frozen=True)
class ShapeInfo:
    """One object entry: its prompt name, role and the physical facts the simulator needs.

    `size_range` is the nominal (x, y, z) size used for placement, one (low, high) pair per axis;
    `real_size` is the approximate rendered extent. The body origin is the success reference point:
    bottom centre for kit shapes and bases (`origin="bottom"`), the geometric centre for boxes and
    pallet/pan/container/square (`origin="center"`). `visual_center` is where the visible centre lies
    in the body frame (the origin for every shape here; kept so a faithful off-centre bowl stays possible).
    """

    name: str
    role: str  # "dragged", "base" or "prop" (sweep bounds/constraints)
    family: str  # "box", "kit", "base" or "prop"
    size_range: tuple[Range, Range, Range]
    real_size: tuple[float, float, float]
    symmetry: float | None
    profile: str
    fixed: bool = False
    mass: float = 0.1
    friction: float = 1.0
    kit_factor: float | None = None
    collides: bool = True
    origin: str = "bottom"
    visual_center: tuple[float, float] = (0.0, 0.0)
    alias: str | None = None
    novel_name: str | None = None

    @property
    def nominal_size(self) -> tuple[float, float, float]:
        """The upper end of each nominal range (the size most entries declare)."""
        return (self.size_range[0][1], self.size_range[1][1], self.size_range[2][1])


def _fixed(x: float, y: float, z: float) -> tuple[Range, Range, Range]:
    return ((x, x), (y, y), (z, z))


_PI = math.pi
_KIT = {1.8: _fixed(0.144, 0.144, 0.036), 1.7: _fixed(0.136, 0.136, 0.034), 1.6: _fixed(0.128, 0.128, 0.032)}
_KIT_RANGE = ((0.128, 0.144), (0.128, 0.144), (0.032, 0.036))


def _kit(name: str, f: float, real: tuple[float, float], sym: float | None, *, ranged: bool = False,
         profile: str = "undetermined", alias: str | None = None) -> ShapeInfo:
    height = 20 * 0.001 * f / 1.1
    return ShapeInfo(name, "dragged", "kit", _KIT_RANGE if ranged else _KIT[f], (real[0], real[1], height),
                     sym, profile, kit_factor=f, alias=alias)


SHAPES: dict[str, ShapeInfo] = {s.name: s for s in (
    ShapeInfo("block", "dragged", "box", _fixed(0.07, 0.07, 0.07), (0.07, 0.07, 0.07), _PI / 4, "square-like",
              mass=0.01, origin="center", alias="cube"),
    ShapeInfo("shorter block", "dragged", "box", _fixed(0.07, 0.07, 0.03), (0.07, 0.07, 0.03), _PI / 4,
              "square-like", mass=0.01, origin="center", alias="cube"),
    ShapeInfo("small block", "dragged", "box", _fixed(0.03, 0.03, 0.03), (0.03, 0.03, 0.03), None,
              "undetermined", mass=0.001, friction=0.5, origin="center"),
    _kit("letter A", 1.8, (0.090, 0.103), 2 * _PI),
    _kit("letter E", 1.8, (0.058, 0.102), 2 * _PI),
    _kit("letter G", 1.8, (0.082, 0.105), 2 * _PI),
    _kit("letter M", 1.7, (0.092, 0.096), 2 * _PI),
    _kit("letter R", 1.8, (0.073, 0.102), 2 * _PI),
    _kit("letter T", 1.8, (0.108, 0.108), 2 * _PI),
    _kit("letter V", 1.8, (0.085, 0.102), 2 * _PI),
    _kit("cross", 1.6, (0.096, 0.096), _PI),
    _kit("diamond", 1.6, (0.120, 0.096), _PI),
    _kit("triangle", 1.6, (0.096, 0.096), 2 * _PI / 3),
    _kit("flower", 1.8, (0.108, 0.108), _PI / 2),
    _kit("heart", 1.8, (0.103, 0.095), 2 * _PI),
    _kit("hexagon", 1.8, (0.094, 0.108), _PI / 3, ranged=True),
    _kit("pentagon", 1.8, (0.103, 0.098), 2 * _PI / 5, ranged=True),
    _kit("L-shaped block", 1.6, (0.096, 0.096), 2 * _PI, alias="L-shape"),
    _kit("ring", 1.6, (0.096, 0.096), 0.0, profile="circle-like"),
    _kit("round", 1.6, (0.096, 0.096), None, profile="circle-like"),
    _kit("star", 1.8, (0.104, 0.109), 2 * _PI / 5, ranged=True),
    # The original bowl's origin sits about (-0.043, +0.014) off its visual centre (quirk 5). Ours is centred:
    # with a real concave bowl, an object dropped at an off-centre origin lands on the wall and slides, so
    # the reference point is the centre that prompts show (the alternative spec 9.5 allows).
    ShapeInfo("bowl", "base", "base", _fixed(0.17, 0.17, 0.0), (0.20, 0.20, 0.069), 0.0, "circle-like",
              fixed=True),
    ShapeInfo("frame", "base", "base", _fixed(0.225, 0.225, 0.0), (0.18, 0.18, 0.0015), None, "square-like",
              fixed=True, novel_name="zone"),
    ShapeInfo("container", "base", "base", ((0.15, 0.17), (0.15, 0.17), (0.05, 0.05)), (0.16, 0.16, 0.0475),
              None, "square-like", fixed=True, friction=0.3, origin="center"),
    ShapeInfo("square", "base", "base", _fixed(0.2, 0.04, 0.001), (0.24, 0.24, 0.001), None, "square-like",
              fixed=True, origin="center"),
    ShapeInfo("pallet", "base", "base", _fixed(0.21, 0.175, 0.035), (0.21, 0.175, 0.026), None, "square-like",
              fixed=True, origin="center"),
    ShapeInfo("pan", "base", "base", _fixed(0.16, 0.24, 0.03), (0.293, 0.168, 0.042), 0.0, "circle-like",
              fixed=True, origin="center"),
    ShapeInfo("three-sided rectangle", "prop", "prop", _fixed(0.2, 0.2, 0.0), (0.24, 0.22, 0.001), None,
              "undetermined", fixed=True, collides=False, origin="center"),
    ShapeInfo("line", "prop", "prop", _fixed(0.25, 0.04, 0.001), (0.25, 0.04, 0.001), None, "undetermined",
              fixed=True, collides=False, origin="center"),
)}

DRAGGED_SHAPES = tuple(n for n, s in SHAPES.items() if s.role == "dragged")
ORIGINAL_BOWL_OFFSET = (-0.043, 0.014)  # documented, deliberately not reproduced (see the bowl entry)
BASE_SHAPES = tuple(n for n, s in SHAPES.items() if s.role == "base")
PROP_SHAPES = tuple(n for n, s in SHAPES.items() if s.role == "prop")
# Spec 3.3: used by rotate/twist by default.
ASYMMETRIC_SHAPES = ("letter A", "letter E", "letter G", "letter M", "letter R", "letter T", "letter V",
                     "heart", "L-shaped block")


@dataclass(frozen=True)
class TextureInfo:
    """One texture entry. Plain colours carry `rgb` (0-255); image textures carry the colours they are
    drawn with (`colors`, names from COLORS) and a `pattern` name, and render on a white base colour."""

    name: str
    kind: str  # "color" or "image"
    rgb: tuple[float, float, float] | None = None
    pattern: str | None = None  # stripe, polka dot, swirl, paisley, or one of NAMED_PATTERNS
    colors: tuple[str, ...] = ()
    dark: bool = False

    @property
    def rgba(self) -> tuple[float, float, float, float]:
        """The RGBA (0-1) the body is drawn with: its colour, or white under an image texture."""
        if self.rgb is None:
            return (1.0, 1.0, 1.0, 1.0)
        return (self.rgb[0] / 255, self.rgb[1] / 255, self.rgb[2] / 255, 1.0)


COLORS: dict[str, tuple[float, float, float]] = {
    "blue": (78, 121, 167), "red": (255, 87, 89), "green": (89, 169, 79), "orange": (242, 142, 43),
    "yellow": (237, 201, 72), "purple": (176, 122, 161), "pink": (255, 157, 167), "cyan": (118, 183, 178),
    "olive": (128, 128, 0),
}
GRAY = "gray"
GRAY_RGB = (186.0, 176.0, 172.0)


def darken(rgb: tuple[float, float, float]) -> tuple[float, float, float]:
    """The spec's dark variant: HSV value minus 0.3 (floored at 0), rounded to 0.1 as the spec lists it."""
    h, s, v = colorsys.rgb_to_hsv(*(c / 255 for c in rgb))
    r, g, b = colorsys.hsv_to_rgb(h, s, max(v - 0.3, 0.0))
    return (round(r * 255, 1), round(g * 255, 1), round(b * 255, 1))


def color_rgb(name: str) -> tuple[float, float, float]:
    """RGB (0-255) of a colour word, with or without the `dark ` prefix."""
    if name.startswith("dark "):
        return darken(COLORS[name[5:]])
    return GRAY_RGB if name == GRAY else COLORS[name]


NAMED_PATTERNS = ("brick", "tiles", "wooden", "granite", "plastic", "polka dot", "checkerboard", "tiger",
                  "magma", "rainbow")
PAIRS = (("red", "yellow"), ("red", "green"), ("red", "blue"), ("red", "purple"), ("yellow", "green"),
         ("yellow", "blue"), ("yellow", "purple"), ("green", "blue"), ("green", "purple"), ("blue", "purple"))
SWIRL_COLORS = ("red", "yellow", "green", "blue", "purple")
PLAIN_ORDER = ("blue", "red", "green", "orange", "yellow", "purple", "pink", "cyan", "olive")


def _pair(c1: str, c2: str, pattern: str, dark: bool) -> TextureInfo:
    prefix = "dark " if dark else ""
    colors = (prefix + c1, prefix + c2) if dark else (c1, c2)
    return TextureInfo(f"{prefix}{c1} and {c2} {pattern}", "image", pattern=pattern, colors=colors, dark=dark)


def _build_textures() -> dict[str, TextureInfo]:
    out: list[TextureInfo] = [TextureInfo(n, "image", pattern=n) for n in NAMED_PATTERNS]
    for pattern in ("stripe", "polka dot"):
        out += [_pair(c1, c2, pattern, False) for c1, c2 in PAIRS]
    out += [TextureInfo(f"{c} swirl", "image", pattern="swirl", colors=(c,)) for c in SWIRL_COLORS]
    out += [TextureInfo(f"{c} paisley", "image", pattern="paisley", colors=(c,)) for c in SWIRL_COLORS]
    out += [TextureInfo(c, "color", rgb=COLORS[c]) for c in PLAIN_ORDER]
    # Dark variants: the 8 colours (no dark olive), the stripes, polka dots and swirls.
    out += [TextureInfo(f"dark {c}", "color", rgb=darken(COLORS[c]), dark=True) for c in PLAIN_ORDER[:-1]]
    for pattern in ("stripe", "polka dot"):
        out += [_pair(c1, c2, pattern, True) for c1, c2 in PAIRS]
    out += [TextureInfo(f"dark {c} swirl", "image", pattern="swirl", colors=(f"dark {c}",), dark=True)
            for c in SWIRL_COLORS]
    return {t.name: t for t in out}


TEXTURES: dict[str, TextureInfo] = _build_textures()
# Not one of the 82 entries: the neutral grey some prompt images use (spec 2.5).
EXTRA_TEXTURES: dict[str, TextureInfo] = {GRAY: TextureInfo(GRAY, "color", rgb=GRAY_RGB)}
# The 49 normal entries in the order the tasks' "first half / second half" defaults rely on (spec 3.4).
NORMAL_TEXTURES = tuple(n for n, t in TEXTURES.items() if not t.dark)
DARK_TEXTURES = tuple(n for n, t in TEXTURES.items() if t.dark)
LIGHT_DARK_TEXTURES = tuple(
    n for n in (*PLAIN_ORDER[:-1], *(f"{a} and {b} stripe" for a, b in PAIRS),
                *(f"{a} and {b} polka dot" for a, b in PAIRS), *(f"{c} swirl" for c in SWIRL_COLORS))
    for n in (n, f"dark {n}"))


def texture_info(name: str) -> TextureInfo:
    """Look up a texture (the 82 entries plus `gray`); unknown names raise KeyError."""
    return TEXTURES[name] if name in TEXTURES else EXTRA_TEXTURES[name]


def lighter_darker(name: str) -> str | None:
    """The partner of a texture under the `dark ` prefix rule, or None if it has none."""
    partner = name[5:] if name.startswith("dark ") else f"dark {name}"
    return partner if partner in TEXTURES else None
