"""Rotation vectors (axis * angle), matrices and quaternions, in plain numpy.

The UR controller speaks rotation vectors, MuJoCo quaternions (w x y z); motion is
integrated with matrices and converted at the edges. Small and fast: backends call
these every physics step while the arm moves.
"""

from __future__ import annotations

import math

from trrg_bt.lazy_import import lazy_module

np = lazy_module("numpy")


_EPS = 1e-12


def rotation_matrix(rotation_rad: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """The 3x3 rotation of a rotation vector (Rodrigues' formula)."""
    vector = np.asarray(rotation_rad, dtype=float)
    angle = math.sqrt(float(vector @ vector))
    if angle < _EPS:
        return np.eye(3)
    x, y, z = vector / angle
    cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * cross + (1.0 - math.cos(angle)) * (cross @ cross)


def rotation_vector(matrix: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation matrix, angle in [0, pi].

    Near pi, where the skew part vanishes, the axis comes from the symmetric part; at
    exactly pi the sign whose largest component is positive is returned, so (pi, 0, 0)
    survives a round trip.
    """
    skew = np.array(
        [matrix[2, 1] - matrix[1, 2], matrix[0, 2] - matrix[2, 0], matrix[1, 0] - matrix[0, 1]]
    )
    sin_angle = math.sqrt(float(skew @ skew)) / 2.0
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
    sign = axis[int(np.argmax(np.abs(axis)))] if sin_angle < _EPS else float(axis @ skew)
    return (-axis if sign < 0 else axis) * angle


def rotation_angle(matrix: np.ndarray) -> float:
    """The angle (rad) of a rotation matrix."""
    cos_angle = (float(np.trace(matrix)) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, cos_angle)))


def rotate_about_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def interpolate_rotation(start: np.ndarray, end: np.ndarray, fraction: float) -> np.ndarray:
    """The rotation `fraction` of the way from `start` to `end` (slerp on matrices)."""
    return start @ rotation_matrix(rotation_vector(start.T @ end) * fraction)


def rotate_toward(current: np.ndarray, target: np.ndarray, max_angle_rad: float) -> np.ndarray:
    """Turn `current` toward `target` by at most `max_angle_rad`."""
    relative = rotation_vector(current.T @ target)
    angle = float(np.linalg.norm(relative))
    if angle <= max_angle_rad:
        return target.copy()
    return current @ rotation_matrix(relative * (max_angle_rad / angle))


def matrix_quat(matrix: np.ndarray) -> np.ndarray:
    """The unit quaternion (w x y z) of a rotation matrix, w >= 0 (Shepperd's method)."""
    m = matrix
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return -quat if quat[0] < 0 else quat


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w x y z)."""
    w, x, y, z = (float(v) for v in quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
