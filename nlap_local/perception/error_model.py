"""Error presets: a real describer's measured confusions, as the noisy describer draws them (plain data, no torch)."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from nlap_local.perception.base import DescriberError
from nlap_local.perception.confusion import confusable_shapes, confusable_textures

PRESETS = Path(__file__).resolve().parent / "presets"  # one JSON file per preset, written by `nlap describers fit-preset`
PRIOR = 4.0  # pseudo-observations pulling a rarely seen class's error rate toward the describer's overall rate
CONFUSABLE_MASS = 1.0  # pseudo-count spread over the hand-made look-alikes, so an unseen confusion stays possible


@dataclass(frozen=True)
class NameErrors:
    """How often each true name is read wrong, and as what: smoothed counts of one describer's readings."""

    wrong: dict[str, float]  # true name -> probability of a wrong reading
    instead: dict[str, tuple[tuple[str, ...], tuple[float, ...]]]  # true name -> (names, cumulative weights)
    overall: float

    def error_rate(self, name: str) -> float:
        return self.wrong.get(name, self.overall)

    def misread(self, name: str, u: float, confusable: tuple[str, ...]) -> str:
        """The wrong name a uniform draw `u` lands on (the look-alikes where this name was never measured)."""
        names, cumulative = self.instead.get(name, (confusable, tuple(range(1, len(confusable) + 1))))
        if not names:
            return name
        target = u * cumulative[-1]
        for candidate, bound in zip(names, cumulative, strict=True):
            if target < bound:
                return candidate
        return names[-1]


def name_errors(table: dict[str, dict[str, Any]], confusable: Any) -> NameErrors:
    """From {true: {"n": count, "read": {name: count}}}: per-name error rates shrunk toward the overall rate by
    PRIOR, and wrong readings weighted by their counts plus CONFUSABLE_MASS over the look-alikes."""
    seen = sum(row["n"] for row in table.values())
    errors = sum(row["n"] - row["read"].get(name, 0) for name, row in table.items())
    overall = errors / seen if seen else 0.0
    wrong, instead = {}, {}
    for name, row in table.items():
        wrong[name] = (row["n"] - row["read"].get(name, 0) + PRIOR * overall) / (row["n"] + PRIOR)
        look_alikes = confusable(name)
        weights: dict[str, float] = {n: CONFUSABLE_MASS / len(look_alikes) for n in look_alikes}
        for other, count in row["read"].items():
            if other != name:
                weights[other] = weights.get(other, 0.0) + count
        names = tuple(sorted(weights))
        running, cumulative = 0.0, []
        for n in names:
            running += weights[n]
            cumulative.append(running)
        instead[name] = (names, tuple(cumulative))
    return NameErrors(wrong, instead, overall)


@dataclass(frozen=True)
class RotationErrors:
    """Per shape, how often a reported rotation misses by more than `tolerance`; hits jitter by `hit_sigma`."""

    misses: dict[str, float]
    overall: float
    tolerance: int
    hit_sigma: float

    def turn(self, shape: str, degrees: int, period: int, u: float, v: float) -> int:
        """`degrees` under two uniform draws: a miss lands uniformly beyond the tolerance, a hit near the truth."""
        if period <= 0:
            return degrees
        p = self.misses.get(shape, self.overall)
        half = period // 2
        if u < p and half > self.tolerance:
            sign = 1 if u < p / 2 else -1
            error = sign * (self.tolerance + 1 + min(int(v * (half - self.tolerance)), half - self.tolerance - 1))
        else:
            w = (u - p) / (1 - p) if p < 1 else u
            normal = math.sqrt(-2.0 * math.log1p(-w)) * math.cos(2 * math.pi * v)
            error = max(-self.tolerance, min(self.tolerance, round(self.hit_sigma * normal)))
        return (degrees + error) % period


@dataclass(frozen=True)
class GroupErrors:
    """Name, rotation and miss errors of one group of pictures (prompt pictures, or the workspace)."""

    shapes: NameErrors
    textures: NameErrors
    rotation: RotationErrors
    p_missed: float  # an object ground truth lists that the describer does not list at all


@dataclass(frozen=True)
class ErrorModel:
    """One preset: the errors a describer makes in prompt pictures and in the workspace, fitted apart (a
    describer may read one better than the other), with where they were measured."""

    name: str
    prompt: GroupErrors
    workspace: GroupErrors
    source: dict[str, Any]  # describer, weights sha256, bench, seeds, command


def preset_sha256(name: str) -> str:
    """The sha256 of a preset's file (records name it, so a refitted preset is a changed setting)."""
    load_preset(name)
    return hashlib.sha256((PRESETS / f"{name}.json").read_bytes()).hexdigest()


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESETS.glob("*.json"))


@cache
def load_preset(name: str) -> ErrorModel:
    """The preset `name` (a file of PRESETS); an unknown name is an error that lists the shipped ones."""
    path = PRESETS / f"{name}.json"
    if not name or not path.is_file():
        raise DescriberError(f"The 'noisy' describer has no preset {name!r}.",
                             hint=f"Shipped presets: {', '.join(preset_names()) or 'none'}; "
                                  "`nlap describers fit-preset` writes one.")
    return from_dict(json.loads(path.read_text()))


def from_dict(data: dict[str, Any]) -> ErrorModel:
    groups = data["groups"]
    return ErrorModel(data["preset"], group_errors(groups["prompt"]), group_errors(groups["scene"]),
                      {k: data[k] for k in ("describer", "weights_sha256", "bench", "seeds", "command")})


def group_errors(data: dict[str, Any]) -> GroupErrors:
    rotation = data["rotation"]
    by_shape = rotation["by_shape"]
    rotated = sum(r["n"] for r in by_shape.values())
    overall = sum(r["misses"] for r in by_shape.values()) / rotated if rotated else 0.0
    misses = {shape: (r["misses"] + PRIOR * overall) / (r["n"] + PRIOR) for shape, r in by_shape.items()}
    missed = data["missed"]
    return GroupErrors(name_errors(data["shape"], confusable_shapes), name_errors(data["texture"], confusable_textures),
                       RotationErrors(misses, overall, int(rotation["tolerance"]), float(rotation["hit_sigma"])),
                       missed["missed"] / missed["n"] if missed["n"] else 0.0)
