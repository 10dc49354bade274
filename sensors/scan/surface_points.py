"""Depth pixels made into points: each touched pixel of the sensing patch laid along the
roller surface's normal, as deep as the gel was pressed (the object's surface there)."""

from __future__ import annotations

import numpy as np

from trrg_bt.sensors.scan.patch_grid import PatchGrid

MIN_TOUCH_MM = 0.02  # shallower pixels are the gel's noise, not the object


def lift_along_normal(
    depth_mm: np.ndarray,
    grid: PatchGrid,
    first_row: int = 0,
    min_touch_mm: float = MIN_TOUCH_MM,
):
    """The object's surface under the touched pixels of `depth_mm`, rows of the patch from
    `first_row` on: points (N x 3, m) in the roller's stator frame, f(u, v) - depth n(u, v)
    (x towards the object at v = 0, y the way a positive roller speed moves the surface, z
    along the axis), with the pixels' (row, col) in the patch and depth (mm)."""
    band = np.asarray(depth_mm, float)
    row, col = np.nonzero(band > min_touch_mm)
    depth = band[row, col]
    row = row + first_row
    u, v = grid.pixel_to_uv(col, row)
    geometry = grid.geometry
    points = geometry.point(u, v) - (depth / 1000.0)[:, None] * geometry.normal(u, v)
    return points, row, col, depth
