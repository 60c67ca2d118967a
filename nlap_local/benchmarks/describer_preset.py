"""Fitting an error preset: a describer's readings of renders it never trained on, counted against ground truth."""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

from nlap_local.benchmarks.describers import GROUPS, ROTATION_TOLERANCE, Tally, measure
from nlap_local.eval.describer_training import PRESET_SEEDS

COMMAND = "nlap describers fit-preset"


def fit(describer: str = "learned", seeds: range = PRESET_SEEDS, bench: str = "kit", *,
        command: str = COMMAND, progress: bool = False) -> dict[str, Any]:
    """The preset (the JSON error_model.from_dict reads) of `describer` on every task and level of `seeds`."""
    measured = measure(describer, seeds, progress=progress, bench_name=bench)
    return {"preset": describer, "describer": describer, "weights_sha256": weights_sha256(describer),
            "bench": bench, "seeds": [seeds.start, seeds.stop - 1], "command": command,
            "episodes": measured.episodes, "groups": {name: counts(measured.groups[name]) for name in GROUPS}}


def counts(tally: Tally) -> dict[str, Any]:
    """Per true name its readings, per shape its rotation misses, the hits' spread and the objects not listed."""
    shapes, textures, rotations = tally.shapes, tally.textures, tally.rotation_errors
    truth, matched = tally.truth, tally.matched
    hits = [error for _, _, error in rotations if abs(error) <= ROTATION_TOLERANCE]
    by_shape: dict[str, dict[str, int]] = {}
    for shape, _, error in sorted(rotations):
        row = by_shape.setdefault(shape, {"n": 0, "misses": 0})
        row["n"] += 1
        row["misses"] += abs(error) > ROTATION_TOLERANCE
    return {"shape": table(shapes), "texture": table(textures),
            "rotation": {"tolerance": ROTATION_TOLERANCE, "by_shape": by_shape,
                         "hit_sigma": round(math.sqrt(sum(e * e for e in hits) / len(hits)), 3) if hits else 0.0},
            "missed": {"n": truth, "missed": truth - matched}}


def table(pairs: Counter[tuple[str, str]]) -> dict[str, dict[str, Any]]:
    """{true: {"n": count, "read": {name: count}}}, sorted, from (true, read) counts."""
    out: dict[str, dict[str, Any]] = {}
    for (true, read), n in sorted(pairs.items()):
        row = out.setdefault(true, {"n": 0, "read": {}})
        row["n"] += n
        row["read"][read] = n
    return out


def weights_sha256(describer: str) -> str | None:
    """The sha256 of the weights a learned describer reads (its preset goes stale when they change)."""
    if describer.partition(":")[0] != "learned":
        return None
    from nlap_local.perception.learned import CARD

    return str(json.loads(CARD.read_text())["sha256"])


def write(preset: dict[str, Any], folder: Path, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps({**preset, "preset": name}, indent=1, sort_keys=False) + "\n")
    return path
