"""Shared foundations: errors, paths, lazy registries, hashing."""
