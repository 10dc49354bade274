"""Small rigid-body helpers for the mock: rotation vectors, rate limits.

The UR controller speaks rotation vectors (axis * angle); the mock integrates motion
with rotation matrices and converts at its edges.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-12


def rotation_matrix(rotation_rad: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """The 3x3 rotation of a rotation vector (Rodrigues' formula)."""
    vector = np.asarray(rotation_rad, dtype=float)
    angle = float(np.linalg.norm(vector))
    if angle < _EPS:
        return np.eye(3)
    k = vector / angle
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * cross + (1.0 - math.cos(angle)) * cross @ cross


def rotation_vector(matrix: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation matrix, angle in [0, pi].

    Uses R = cI + s[k]x + (1 - c)kk^T: the angle from atan2(s, c) and, near pi where
    s vanishes, the axis from the symmetric part. At exactly pi the axis sign is
    ambiguous; the one whose largest component is positive is returned, so (pi, 0, 0)
    survives a round trip.
    """
    skew = np.array(
        [matrix[2, 1] - matrix[1, 2], matrix[0, 2] - matrix[2, 0], matrix[1, 0] - matrix[0, 1]]
    )
    sin_angle = float(np.linalg.norm(skew)) / 2.0
    cos_angle = (float(np.trace(matrix)) - 1.0) / 2.0
    angle = math.atan2(sin_angle, cos_angle)
    if angle < _EPS:
        return np.zeros(3)
    if sin_angle > 1e-3 or cos_angle > 0.0:
        return skew / (2.0 * sin_angle) * angle
    symmetric = (matrix + matrix.T) / 2.0 - cos_angle * np.eye(3)  # (1 - c) k k^T
    i = int(np.argmax(np.diag(symmetric)))
    axis = symmetric[:, i] / math.sqrt(max(symmetric[i, i], _EPS))
    axis /= np.linalg.norm(axis)
    if sin_angle < _EPS:  # pi within rounding: the canonical sign
        sign = axis[int(np.argmax(np.abs(axis)))]
    else:
        sign = float(axis @ skew)
    if sign < 0:
        axis = -axis
    return axis * angle


def rotation_angle(matrix: np.ndarray) -> float:
    """The angle (rad) of a rotation matrix."""
    return float(np.linalg.norm(rotation_vector(matrix)))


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
