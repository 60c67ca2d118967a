"""Field-by-field comparison of two runs' records (and transcripts), ignoring the wall-clock fields."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from nlap_local.eval.store import RecordStore, cell_key

# Everything a record or transcript holds that measures time rather than results.
TIMING_FIELDS = frozenset({"seconds", "finished_at", "prefill_seconds", "decode_seconds"})


def record_differences(a: Iterable[Mapping[str, Any]], b: Iterable[Mapping[str, Any]],
                       ignore: Iterable[str] = TIMING_FIELDS) -> list[str]:
    """One line per difference: "<cell>: <field>: <a> != <b>", and cells that only one side has."""
    skip = set(ignore)
    left, right = ({"/".join(cell_key(r)): r for r in side} for side in (a, b))
    out = [f"{key}: only in the {'first' if key in left else 'second'} run" for key in sorted(left.keys() ^ right.keys())]
    for key in sorted(left.keys() & right.keys()):
        out.extend(f"{key}: {d}" for d in value_differences(left[key], right[key], skip))
    return out


def value_differences(a: Any, b: Any, ignore: set[str], path: str = "") -> list[str]:
    """Differences between two JSON values, named by their dotted path; keys in `ignore` are skipped anywhere."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = []
        for key in sorted((a.keys() | b.keys()) - ignore):
            where = f"{path}.{key}" if path else str(key)
            if key not in a or key not in b:
                out.append(f"{where}: only in the {'first' if key in a else 'second'} run")
            else:
                out.extend(value_differences(a[key], b[key], ignore, where))
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in value_differences(x, y, ignore, f"{path}[{i}]")]
    return [] if a == b else [f"{path or 'value'}: {_short(a)} != {_short(b)}"]


def run_differences(run_a: Path, run_b: Path, ignore: Iterable[str] = TIMING_FIELDS) -> list[str]:
    """Differences between two run folders: their records, and their transcripts (every one a record names or
    that lies on disk), a transcript that only one run has or that neither has but a record names included."""
    skip = set(ignore)
    a, b = (RecordStore(run / "records.jsonl").load(repair=False).records for run in (run_a, run_b))
    out = record_differences(a, b, skip)
    names = transcript_names(run_a, a) | transcript_names(run_b, b)
    for name in sorted(names):
        present = [(run / name).is_file() for run in (run_a, run_b)]
        if all(present):
            docs = [json.loads((run / name).read_text(encoding="utf-8")) for run in (run_a, run_b)]
            out.extend(f"{name}: {d}" for d in value_differences(docs[0], docs[1], skip))
        elif any(present):
            out.append(f"{name}: transcript only in the {'first' if present[0] else 'second'} run")
        else:
            out.append(f"{name}: transcript named by a record but missing from both runs")
    return out


def transcript_names(run: Path, records: Iterable[Mapping[str, Any]]) -> set[str]:
    """The transcripts of a run folder, relative to it: those its records name and the JSON files on disk."""
    named = {str(r["transcript"]) for r in records if r.get("transcript")}
    folder = run / "transcripts"
    on_disk = {str(path.relative_to(run)) for path in folder.rglob("*.json")} if folder.is_dir() else set()
    return named | on_disk


def _short(value: Any) -> str:
    text = json.dumps(value, ensure_ascii=False, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."
