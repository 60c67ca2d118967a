"""One merge of decoding settings: the model's catalog [decoding] < the sweep's < the command line."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from nlap_local.backends.protocol import Sampling
from nlap_local.core.errors import ConfigError

# name in a sweep's [decoding] table and on the command line -> Sampling field
FIELDS = {"temperature": "temperature", "top_p": "top_p", "top_k": "top_k", "max_tokens": "max_tokens",
          "seed": "seed"}


LIMITS = {"temperature": ">= 0", "top_p": "in (0, 1]", "top_k": ">= 0 (0: no top-k cut)", "max_tokens": "1 .. 32768",
          "seed": ">= 0"}


def override_problem(name: str, value: Any) -> str | None:
    """What is wrong with a decoding value no backend could use, or None."""
    if name not in FIELDS:
        return f"is not a decoding setting (known: {', '.join(FIELDS)})"
    integer = isinstance(value, int) and not isinstance(value, bool)
    if name in ("top_k", "max_tokens", "seed") and not integer:
        return f"must be an integer, not {value!r}"
    if not integer and not isinstance(value, float):
        return f"must be a number, not {value!r}"
    bad = {"temperature": value < 0, "top_p": not 0 < value <= 1, "top_k": value < 0,
           "max_tokens": not 1 <= value <= 32768, "seed": value < 0}[name]
    return f"must be {LIMITS[name]}, not {value!r}" if bad else None


def check_override(name: str, value: Any) -> None:
    """Refuse a decoding value no backend can use; the message names the setting."""
    problem = override_problem(name, value)
    if problem:
        raise ConfigError(f"Decoding setting '{name}' {problem}.")


def merge(model: str | None, *layers: Mapping[str, Any]) -> Sampling:
    """The sampling settings for `model`: its catalog entry's [decoding] (kit defaults for a baseline or an
    unknown model), then each layer's settings that are not None, later layers winning."""
    from nlap_local.backends.catalog import Decoding, load_catalog

    catalog = load_catalog()
    base = catalog[model].decoding if model in catalog else Decoding()
    values: dict[str, Any] = {f: getattr(base, f) for f in FIELDS.values()}
    for layer in layers:
        for name, value in layer.items():
            if value is not None:
                check_override(name, value)
                values[FIELDS[name]] = value
    return Sampling(temperature=float(values["temperature"]), top_p=float(values["top_p"]), top_k=int(values["top_k"]),
                    max_tokens=int(values["max_tokens"]), seed=int(values["seed"]))


def as_record(sampling: Sampling) -> dict[str, Any]:
    """The settings as a record keeps them (stop strings are the planner's, not a setting)."""
    data = asdict(sampling)
    data.pop("stop", None)
    return data
