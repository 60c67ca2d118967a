"""Per-cell fingerprints: a versioned hash of every setting that changes an episode's output, known before it runs."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from nlap_local.core.hashing import sha256_text
from nlap_local.eval.sweep import NO_CONDITION, ORACLE, Cell, SweepConfig

FINGERPRINT_VERSION = 1  # bump when the settings below change meaning, so old fingerprints never match by accident


class Fingerprints:
    """Computes the settings and fingerprint of a sweep's cells (catalog and prompt files read once)."""

    def __init__(self, config: SweepConfig) -> None:
        self.config = config
        self._memo: dict[tuple[str, ...], dict[str, Any]] = {}

    def settings(self, cell: Cell) -> dict[str, Any]:
        """What decides the cell's output beyond its key (task, level, seed, model, condition, describer,
        bench): what the bench says decides its episodes (the kit: the task's version and the hash of its
        sampling-and-check code), every option of the configured describer, and for a model also the weights'
        sha256, the backend, the merged decoding settings and the prompt files' hash."""
        memo_key = (cell.task, cell.model, cell.condition, cell.describer, cell.bench)
        if memo_key not in self._memo:
            self._memo[memo_key] = self._settings(cell)
        return self._memo[memo_key]

    def _settings(self, cell: Cell) -> dict[str, Any]:
        from nlap_local.eval.benches import KIT, get_bench

        bench = get_bench(cell.bench)
        out: dict[str, Any] = {"fingerprint_version": FINGERPRINT_VERSION, **bench.settings(cell.task)}
        if cell.bench != KIT:  # only when set: the kit's records from before benches keep their fingerprints
            out["bench"] = cell.bench
        if cell.model != ORACLE:  # the oracle reads no description
            # every option, defaults included: the label names only those that differ, so a default that
            # changes under the same label ("noisy:p_shape=0.2") is a changed setting, refused on resume
            out["describer"] = describer_options(cell.describer)
        if cell.is_baseline:
            return out
        from nlap_local.backends.factory import BACKENDS
        from nlap_local.backends.ids import SERVER_BATCHED
        from nlap_local.backends.modelref import resolve_model
        from nlap_local.eval.decoding import as_record, merge
        from nlap_local.policy.prompts import prompt_hash

        entry = resolve_model(cell.model)
        backend = BACKENDS.canonical(self.config.backend or entry.backends[0])
        if entry.origin is not None:  # a server model: what the server said it serves, and how it is asked
            out["model_origin"] = entry.origin
        out.update({"model_sha256": entry.sha256,
                    "backend": backend,
                    "decoding": as_record(merge(cell.model, self.config.decoding)),
                    "prompt": prompt_hash(cell.condition if cell.condition != NO_CONDITION else "zero_shot",
                                          bench.facts(cell.task).example_task)})
        if self.config.batch_invariant and backend not in SERVER_BATCHED:  # the same text at any parallel
            out["batch_invariant"] = True
        else:
            if self.config.parallel > 1:  # batched matrix products may round differently (docs/eval.md)
                out["parallel"] = self.config.parallel
            if self.config.speculate and backend == "llama_cpp":  # so may a step's guessed rows
                out["speculate"] = self.config.speculate
        if self.config.n_ctx is not None:  # the KV buffer's size may change how attention rounds
            out["n_ctx"] = self.config.n_ctx
        return out

    def of(self, cell: Cell) -> str:
        return fingerprint(self.settings(cell))


def describer_options(label: str) -> dict[str, Any]:
    """Every option of the describer a label configures, by name, as JSON values (defaults included), and what
    else decides its output under the same options (its `provenance`: weights, presets, noise stream)."""
    from nlap_local.perception import describer_spec
    from nlap_local.perception.base import options_of

    made = describer_spec(label).make()
    out = options_of(made)
    provenance = getattr(made, "provenance", None)
    if callable(provenance):
        out["provenance"] = provenance()
    return out


def fingerprint(settings: Mapping[str, Any]) -> str:
    """`fp<version>-<16 hex>` over the settings' canonical JSON."""
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return f"fp{FINGERPRINT_VERSION}-{sha256_text(text)[:16]}"


def _flat(settings: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in settings.items():
        if isinstance(value, Mapping):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def changes(old: Mapping[str, Any] | None, new: Mapping[str, Any]) -> list[str]:
    """The settings that differ, as "name: old -> new" (a record with no settings predates fingerprints)."""
    if not old:
        return ["fingerprint: none (a record written before fingerprints) -> " + fingerprint(new)]
    before, after = _flat(old), _flat(new)
    return [f"{k}: {before.get(k, '(unset)')} -> {after.get(k, '(unset)')}"
            for k in sorted(set(before) | set(after)) if before.get(k) != after.get(k)]


def summarize(changed: Sequence[list[str]], limit: int = 6) -> list[str]:
    """Change lines counted over cells, most common first: "decoding.max_tokens: 1024 -> 512 (60 cells)"."""
    counts: dict[str, int] = {}
    for lines in changed:
        for line in lines:
            counts[line] = counts.get(line, 0) + 1
    ranked = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    out = [f"{line} ({n} cell{'s' if n != 1 else ''})" for line, n in ranked[:limit]]
    if len(ranked) > limit:
        out.append(f"... and {len(ranked) - limit} more")
    return out
