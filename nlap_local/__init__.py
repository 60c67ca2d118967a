"""nlap-local: an offline, CPU-only reproduction kit for Natural Language as Policies."""

__version__ = "0.1.0"
