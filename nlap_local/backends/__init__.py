"""LLM backends, the model catalog and model fetching."""

from nlap_local.backends.capabilities import Capabilities
from nlap_local.backends.check import check_backend
from nlap_local.backends.check_report import BackendCheckError, BackendReport
from nlap_local.backends.constraint import (
    OutputConstraint,
    ParsedOutput,
    ReasoningPrefix,
    with_reasoning_field,
)
from nlap_local.backends.factory import load_backend, load_local_backend
from nlap_local.backends.ids import BACKEND_IDS, BACKENDS, LOCAL_BACKENDS
from nlap_local.backends.options import LocalOptions
from nlap_local.backends.protocol import (
    Backend,
    Completion,
    GenerationRequest,
    LocalBackend,
    Message,
    Sampling,
    prefix_order,
)

__all__ = [
    "BACKENDS", "BACKEND_IDS", "LOCAL_BACKENDS", "Backend", "BackendCheckError", "BackendReport", "Capabilities",
    "Completion", "GenerationRequest", "LocalBackend", "LocalOptions", "Message", "OutputConstraint",
    "ParsedOutput", "ReasoningPrefix", "Sampling", "check_backend", "load_backend", "load_local_backend",
    "prefix_order", "with_reasoning_field",
]
