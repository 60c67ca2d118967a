"""Describers: turn prompt images, frames and scenes into object descriptions."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from nlap_local.core.registry import LazyRegistry
from nlap_local.perception.description import (
    SPACE_HEIGHT,
    SPACE_WIDTH,
    EpisodeDescription,
    Extent,
    ImageDescription,
    ObjectDescription,
    Point,
)

if TYPE_CHECKING:
    from nlap_local.env.privileged import Privileged
    from nlap_local.env.view import EpisodeView
    from nlap_local.perception.base import Describer

_P = "nlap_local.perception."
DESCRIBERS = LazyRegistry("describer", {
    "ground_truth": _P + "ground_truth:GroundTruth",
    "noisy": _P + "noisy:Noisy",
    "learned": _P + "learned:Learned",
    "pixels": _P + "pixels:Pixels",
    "vlm": _P + "vlm:Vlm",
}, aliases={"gt": "ground_truth", "mock": "ground_truth"})
OPTIONS_MARK = ":"  # "noisy:p_shape=0.2,sigma=8": a describer's name, then its options
FOLDER_SAFE = re.compile(r"[A-Za-z0-9_.:=,+-]+")

__all__ = ["DESCRIBERS", "SPACE_HEIGHT", "SPACE_WIDTH", "DescriberSpec", "EpisodeDescription", "Extent",
           "ImageDescription", "ObjectDescription", "Point", "describe", "describer", "describer_folder", "describer_spec"]


@dataclass(frozen=True)
class DescriberSpec:
    """A describer as a sweep chooses it: its registry name and the options that differ from its defaults (in
    the order its dataclass declares them), so that equal describers have equal specs."""

    name: str
    options: tuple[tuple[str, object], ...] = ()

    @property
    def label(self) -> str:
        """What cells, records, report columns and transcript folders call it: "noisy", "noisy:p_shape=0.2"."""
        if not self.options:
            return self.name
        return self.name + OPTIONS_MARK + ",".join(f"{key}={_shown(value)}" for key, value in self.options)

    def make(self) -> Describer:
        """The configured describer."""
        return describer(self.name, **dict(self.options))


def describer_folder(label: str) -> str:
    """A folder name for a describer's label: the label where it is safe as one, else its name and a hash of it
    (a `vlm:model=openai:http://...` label holds slashes)."""
    if FOLDER_SAFE.fullmatch(label):
        return label
    from nlap_local.core.hashing import sha256_text

    return f"{label.partition(OPTIONS_MARK)[0]}-{sha256_text(label)[:8]}"


def describer_spec(name: str, options: dict[str, object] | None = None) -> DescriberSpec:
    """The spec for a name, a label ("noisy:p_shape=0.2,sigma=8") or a name with `options` (strings are
    converted as on the command line); unknown names and options are errors that suggest the closest."""
    base, mark, written = name.partition(OPTIONS_MARK)
    given: dict[str, object] = {}
    if mark:
        for pair in filter(None, (p.strip() for p in written.split(","))):
            key, eq, value = pair.partition("=")
            if not eq or not key.strip():
                from nlap_local.perception.base import DescriberError

                raise DescriberError(f"Describer '{name}': expected KEY=VALUE options after '{OPTIONS_MARK}', "
                                     f"got {pair!r}.")
            given[key.strip()] = value.strip()
    given.update(options or {})
    from nlap_local.perception.base import options_of

    made = describer(base.strip(), **given)
    defaults = options_of(type(made)())
    changed = tuple((key, value) for key, value in options_of(made).items() if value != defaults[key])
    return DescriberSpec(DESCRIBERS.canonical(base.strip()), changed)


def describer(name: str = "ground_truth", **options: object) -> Describer:
    """The describer registered as `name`, configured with `options` (strings are converted)."""
    from nlap_local.perception.base import from_options

    canonical = DESCRIBERS.canonical(name)
    cls: type[Describer] = DESCRIBERS.load(canonical)
    return from_options(cls, canonical, options)


def describe(view: EpisodeView, describer: str = "ground_truth", *, privileged: Privileged | None = None,
             seed: int | None = None, **options: object) -> EpisodeDescription:
    """Describe an episode as the planner will read it.

    `privileged` reaches the describer only if it needs it (ground truth does). `seed` feeds the describer's
    own randomness (the noisy describer's errors); None uses the episode's seed. The order scene objects are
    listed in always comes from the episode's seed alone.
    """
    chosen = describer_spec(describer, options).make()
    return chosen.describe(view, view.seed if seed is None else seed,
                           privileged if chosen.needs_privileged else None)


def _shown(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):  # repr round-trips; "8" reads back as 8.0
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    return str(value)
