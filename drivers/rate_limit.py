"""Stepping a setpoint toward its target at a limited rate, one simulated step at a time.

The one rule behind every rate-limited setpoint the simulated backends move: the TCP,
the mock's joints, the sim's pivot drive. Shared so that both backends limit alike.
"""

from __future__ import annotations

import math

import numpy as np


def move_toward(value: float, target: float, max_step: float) -> float:
    """`value` moved toward `target` by at most `max_step` (a rate limit for one step)."""
    if abs(target - value) <= max_step:
        return target
    return value + math.copysign(max_step, target - value)


def move_toward_vector(value: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """Like `move_toward`, for vectors: the step is limited in length, not per axis."""
    delta = target - value
    length = float(np.linalg.norm(delta))
    if length <= max_step:
        return np.array(target, dtype=float)
    return value + delta * (max_step / length)
