"""Describers: turn prompt images, frames and scenes into object descriptions."""
