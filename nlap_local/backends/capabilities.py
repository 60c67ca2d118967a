"""What a backend can do, declared once per backend as a frozen record (read it, never probe for attributes)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

# How an OutputConstraint is enforced while the text is generated:
#   "llguidance"  token masks in this process (the local backends)
#   "json_schema", "json_object", "gbnf"  sent to a server in that dialect (see http_dialects.py)
#   "none"  nothing enforces it; the reply is only validated afterwards
ConstraintMode = Literal["llguidance", "json_schema", "json_object", "gbnf", "none"]
CONSTRAINT_MODES: tuple[ConstraintMode, ...] = ("llguidance", "json_schema", "json_object", "gbnf", "none")


@dataclass(frozen=True, kw_only=True)
class Capabilities:
    """A backend's declared abilities. Every flag defaults to False: a backend claims only what it does.

    `constraint`: how an output constraint is enforced (see ConstraintMode); every backend validates the
    reply against it afterwards whatever the mode.
    `free_reasoning`: the mode can enforce free-text reasoning before the JSON (`ReasoningPrefix`).
    `prefix_reuse`: the backend keeps the KV state of the previous prompt's common prefix and reports it
    in `prompt_tokens_reused` (a server may keep its own; then the counts are what it reports).
    `token_ids`: `Completion.token_ids` holds the completion's tokens.
    `deterministic`: the same greedy request gives the same text, with a cold or a warm cache.
    `seeded_sampling`: at temperature > 0 the same `Sampling.seed` gives the same text.
    `fast_forward`: tokens the grammar forces can be decoded as one batch (`LocalBackend.fast_forward`).
    `multi_sequence`: several requests can run at once (`BatchBackend.generate_stream`; llama.cpp with
    `LocalOptions.sequences` > 1 decodes them together in one context).
    `images`: messages may carry pictures (`protocol.ImagePart`); a backend without it refuses them. Over
    HTTP it means the parts are sent; whether the served model reads them is the server's (a text-only
    server answers with an error).
    """

    constraint: ConstraintMode = "none"
    free_reasoning: bool = False
    prefix_reuse: bool = False
    token_ids: bool = False
    deterministic: bool = False
    seeded_sampling: bool = False
    fast_forward: bool = False
    multi_sequence: bool = False
    images: bool = False

    def __post_init__(self) -> None:
        if self.constraint not in CONSTRAINT_MODES:
            raise ValueError(f"constraint mode must be one of {CONSTRAINT_MODES}, not {self.constraint!r}")

    def to_dict(self) -> dict[str, Any]:
        """A plain, JSON-ready form (for records and reports)."""
        return asdict(self)
