"""Fast Poisson integration: a height map from its gradient field, the last step of tactile 3-D.

Photometric stereo gives the gel's surface slope at every pixel; depth needs the height whose
gradients best match them. A type-I sine transform solves that exactly in O(N log N).

Conventions (all in pixels of the input image):

- `gx[r, c]` is dz/dcol and `gy[r, c]` is dz/drow at the pixel centre, in height units per
  pixel (pass slopes times the pixel pitch to get heights in the same unit as the pitch).
- Least squares over the pixel edges: each gradient is averaged to the four edges of its
  pixel (the edge between columns c and c+1 gets (gx[r, c] + gx[r, c+1]) / 2), the
  divergence is the net flux through a pixel's edges, and the height solves the 5-point
  Laplacian equation lap z = div g. For gradients sampled from a smooth surface this is
  second-order accurate: the discrete operator and the eigenvalues of its sine basis,
  2 cos(pi k / m) - 2 per axis, belong to the same stencil, so there is no scale error.
- Boundary (Dirichlet): z = 0 on the outermost ring of pixels. With `pad=True` (default)
  the grid is first grown by a few zero-gradient pixels on each side so that each axis's
  transform length m (unknowns + 1 = side - 1 px) is FFT friendly (`next_fast_len`); the ring is
  then that of the grown grid, a few pixels outside the image. The two agree when the
  gradients come from a height that is zero near the image border (a contact patch inside
  the image); otherwise `pad=False` puts the zero ring on the image itself, at any size and
  some speed cost (whole call, one thread: 280x450 in 4.9 ms padded vs 17 ms unpadded,
  480x640 in 17 ms vs 46 ms).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy import fft

MIN_SIDE_PX = 3  # the zero ring plus at least one unknown pixel


def integrate(
    gx: np.ndarray,
    gy: np.ndarray,
    mask: np.ndarray | None = None,
    pad: bool = True,
) -> np.ndarray:
    """Height map (same shape as `gx`, float64) whose gradients best match (gx, gy).

    Args:
        gx: dz/dcol per pixel, (H, W), finite.
        gy: dz/drow per pixel, (H, W), finite.
        mask: optional (H, W) booleans; gradients where it is False count as zero (e.g.
            restrict them to a contact patch).
        pad: grow the grid to FFT-friendly sizes (see the module notes on the boundary).

    Raises:
        ValueError: if the arrays are not 2-D of one shape (at least 3x3), or not finite.
    """
    gx = _as_gradient(gx, "gx")
    gy = _as_gradient(gy, "gy")
    if gx.shape != gy.shape:
        raise ValueError(f"gx and gy must have one shape, got {gx.shape} and {gy.shape}")
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != gx.shape:
            raise ValueError(f"mask shape {mask.shape} does not match gradients {gx.shape}")
        keep = mask.astype(bool)
        gx = np.where(keep, gx, 0.0)
        gy = np.where(keep, gy, 0.0)
    height_px, width_px = gx.shape
    if pad:
        (top, bottom), (left, right) = (_fast_padding(height_px), _fast_padding(width_px))
        gx = np.pad(gx, ((top, bottom), (left, right)))
        gy = np.pad(gy, ((top, bottom), (left, right)))
    else:
        top = left = 0
    z = _solve_dirichlet(divergence(gx, gy))
    return np.ascontiguousarray(z[top : top + height_px, left : left + width_px])


def divergence(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Net edge flux of (gx, gy) through each interior pixel, (H-2, W-2).

    The edge-averaged gradients make this the central difference
    (gx[r, c+1] - gx[r, c-1]) / 2 + (gy[r+1, c] - gy[r-1, c]) / 2.
    """
    return 0.5 * (gx[1:-1, 2:] - gx[1:-1, :-2] + gy[2:, 1:-1] - gy[:-2, 1:-1])


def _solve_dirichlet(div: np.ndarray) -> np.ndarray:
    """Solve lap z = div on the interior; returns z with the zero ring, (h+2, w+2)."""
    rows, cols = div.shape
    z = np.zeros((rows + 2, cols + 2))
    spectrum = fft.dstn(div, type=1)
    spectrum /= _laplacian_eigenvalues(rows, cols)
    z[1:-1, 1:-1] = fft.idstn(spectrum, type=1)
    return z


@lru_cache(maxsize=16)
def _laplacian_eigenvalues(rows: int, cols: int) -> np.ndarray:
    """Eigenvalues of the 5-point Laplacian on a (rows, cols) interior with zero borders."""
    row_eig = 2.0 * np.cos(np.pi * np.arange(1, rows + 1) / (rows + 1)) - 2.0
    col_eig = 2.0 * np.cos(np.pi * np.arange(1, cols + 1) / (cols + 1)) - 2.0
    eigenvalues = row_eig[:, None] + col_eig[None, :]
    eigenvalues.setflags(write=False)
    return eigenvalues


def _fast_padding(side_px: int) -> tuple[int, int]:
    """Pixels to add before and after a side so its transform length (side - 1) is fast."""
    extra = fft.next_fast_len(side_px - 1, real=True) - (side_px - 1)
    return extra // 2, extra - extra // 2


def _as_gradient(values: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2 or min(array.shape) < MIN_SIDE_PX:
        raise ValueError(
            f"{name} must be a 2-D image of at least {MIN_SIDE_PX}x{MIN_SIDE_PX} pixels,"
            f" got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ValueError(
            f"{name} has non-finite values (first at row {bad[0]}, col {bad[1]});"
            " fill or mask them before integrating"
        )
    return array
