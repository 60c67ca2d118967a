"""LLM backends, the model catalog and model fetching."""

from nlap_local.backends.constraint import (
    OutputConstraint,
    ParsedOutput,
    ReasoningPrefix,
    with_reasoning_field,
)
from nlap_local.backends.factory import BACKENDS, load_backend
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import (
    Backend,
    Completion,
    GenerationRequest,
    Message,
    Sampling,
    prefix_order,
)

__all__ = [
    "BACKENDS", "Backend", "Completion", "GenerationRequest", "LocalOptions", "Message", "OutputConstraint",
    "ParsedOutput", "ReasoningPrefix", "Sampling", "load_backend", "prefix_order", "with_reasoning_field",
]
