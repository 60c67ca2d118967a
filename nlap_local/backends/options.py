"""Options for constructing backends (grouped so constructors keep few parameters)."""

from __future__ import annotations

import os
from dataclasses import dataclass


def machine_threads() -> int:
    """Cores this process may use (affinity-aware, so a container's limit is respected)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


SPECULATE_MOST = 16  # guessed tokens a step, at most (`LocalOptions.speculate`)


@dataclass(frozen=True)
class LocalOptions:
    """How a local backend loads its model.

    `n_ctx` defaults to min(catalog context, 4096): planning prompts are short and the KV cache is RAM.
    `allow_online` lets transformers reach the hub (HF_HUB_OFFLINE=1 otherwise).
    """

    n_threads: int | None = None
    n_ctx: int | None = None
    chat_template: str | None = None  # a Jinja text that replaces the catalog's / GGUF's template
    allow_online: bool = False
    verbose: bool = False
    fast_forward: bool = True  # llama.cpp: decode tokens the grammar forces as one batch
    sequences: int = 1  # requests served at once: llama.cpp decodes them together (`generate_stream`)
    # llama.cpp: every request decoded in fixed-shape steps, so its text is the same at any `sequences`
    batch_invariant: bool = False
    # llama.cpp: up to this many tokens a step guessed from the request's own prompt and output, kept where the
    # model picks them (prompt-lookup speculation, in the batch context)
    speculate: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.sequences <= 64:
            raise ValueError(f"sequences must be 1..64, not {self.sequences}")
        if not 0 <= self.speculate <= SPECULATE_MOST:
            raise ValueError(f"speculate must be 0..{SPECULATE_MOST}, not {self.speculate}")

    def threads(self) -> int:
        """Threads to run with."""
        return self.n_threads or machine_threads()

    def context(self, catalog_context: int) -> int:
        """Context window to allocate: `n_ctx` (never past the model's own), else at most 4096."""
        return min(self.n_ctx, catalog_context) if self.n_ctx else min(catalog_context, 4096)
