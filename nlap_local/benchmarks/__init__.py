"""Benchmarks: what the kit costs and how it holds up (simulator, backends, episodes, reuse, stages, fuzzing)."""
