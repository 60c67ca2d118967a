"""Angles: the one rule for folding a yaw or a yaw difference into a half-open turn."""

from __future__ import annotations

import math


def wrap_angle(angle: float) -> float:
    """An angle folded into (-pi, pi]."""
    out = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if out == -math.pi else out
