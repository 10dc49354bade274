"""Small motion helpers for the mock: turning and moving toward targets at limited rates."""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.rotations import rotation_matrix, rotation_vector


def rotate_about_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def interpolate_rotation(start: np.ndarray, end: np.ndarray, fraction: float) -> np.ndarray:
    """The rotation `fraction` of the way from `start` to `end` (slerp on matrices)."""
    relative = rotation_vector(start.T @ end)
    return start @ rotation_matrix(relative * fraction)


def rotate_toward(current: np.ndarray, target: np.ndarray, max_angle_rad: float) -> np.ndarray:
    """Turn `current` toward `target` by at most `max_angle_rad`."""
    relative = rotation_vector(current.T @ target)
    angle = float(np.linalg.norm(relative))
    if angle <= max_angle_rad:
        return target.copy()
    return current @ rotation_matrix(relative * (max_angle_rad / angle))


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
        return target.copy()
    return value + delta * (max_step / length)
