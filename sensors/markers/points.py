"""Marker positions as the tracker handles them: checked (N, 2) arrays of (col, row) px,
and the same points as complex numbers, on which shifts and affine maps are one-liners."""

from __future__ import annotations

import numpy as np


def checked_points(name: str, xy) -> np.ndarray:
    points = np.ascontiguousarray(xy, dtype=np.float64)  # C order: `as_complex` views it
    if points.size == 0:
        return np.zeros((0, 2))
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"{name} must be an (N, 2) array of (col, row) px, got {points.shape}")
    if np.isfinite(points).all():
        return points
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} has {int(bad.sum())} non-finite point(s), first at row {row}:"
            f" {points[row].tolist()}; leave undetected markers out instead of passing NaN"
        )
    return points


def as_complex(xy: np.ndarray) -> np.ndarray:
    """(n, 2) points as n complex numbers (a view where the points are C-ordered float64)."""
    if xy.dtype == np.float64 and xy.flags.c_contiguous:
        return xy.view(np.complex128)[:, 0]
    return xy[:, 0] + 1j * xy[:, 1]


def as_points(values: np.ndarray) -> np.ndarray:
    """n complex numbers as (n, 2) points (a copy: results must not share memory)."""
    return np.ascontiguousarray(values, dtype=np.complex128).view(np.float64).reshape(-1, 2).copy()


def small_median(values: np.ndarray) -> float:
    """np.median of a small 1-D array, without its overhead."""
    ordered = np.sort(values)
    n = len(ordered)
    return float(ordered[(n - 1) // 2] + ordered[n // 2]) / 2
