"""Rotation vectors (axis * angle), the UR controller's orientation format, and matrices."""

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
