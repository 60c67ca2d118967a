"""The original VIMA-Bench, run in its own environment and reached through a worker process (issue 36)."""
