"""Evaluation: rollouts, resumable sweeps, stores and reports."""
