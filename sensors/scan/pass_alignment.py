"""The passes of a scan registered to each other: each pass drawn as a relief image on the
unrolled surface, then shifted to where it best matches the passes before it (normalised
cross-correlation over a few millimetres), as the paper aligned its cup's passes."""

from __future__ import annotations

import numpy as np

MIN_OVERLAP_PX = 150  # pixels with relief in both the pass and the passes before
MIN_TEXTURE_MM = 0.06  # relief varying less than this in the overlap has nothing to match
# A shift must raise the correlation by this much over none: a plain wall matches itself
# almost as well anywhere along it, and the roller's word is better than noise.
MIN_GAIN = 0.03


def rasterise(
    across_mm: np.ndarray,
    along_mm: np.ndarray,
    values: np.ndarray,
    origin_mm: tuple[float, float],
    shape: tuple[int, int],
    px_per_mm: float,
    empty: float = 0.0,
):
    """Points' values drawn into an image (rows along, columns across; the largest wins;
    `empty` where no point falls)."""
    image = np.full(shape, empty, np.float32)
    cols = np.round((np.asarray(across_mm) - origin_mm[0]) * px_per_mm).astype(int)
    rows = np.round((np.asarray(along_mm) - origin_mm[1]) * px_per_mm).astype(int)
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    np.maximum.at(
        image, (rows[inside], cols[inside]), np.asarray(values)[inside].astype(np.float32)
    )
    return image


def best_shift_px(mosaic: np.ndarray, image: np.ndarray, search_px: tuple[int, int]):
    """(columns, rows) to move `image` by so that it best matches `mosaic` (same shape)
    where both have relief; (0, 0) when they do not overlap enough to tell."""
    reach_c, reach_r = search_px
    rows, cols = np.nonzero(image > 0)
    if not len(rows):
        return (0, 0)
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    part = image[r0:r1, c0:c1]
    padded = np.pad(mosaic, ((reach_r, reach_r), (reach_c, reach_c)))[
        r0 : r1 + 2 * reach_r, c0 : c1 + 2 * reach_c
    ]
    touched = part > 0

    def score(dc: int, dr: int) -> float:
        window = padded[
            reach_r + dr : reach_r + dr + part.shape[0], reach_c + dc : reach_c + dc + part.shape[1]
        ]
        both = touched & (window > 0)
        if both.sum() < MIN_OVERLAP_PX:
            return -np.inf
        a, b = window[both], part[both]
        if float(np.ptp(a)) < MIN_TEXTURE_MM or float(np.ptp(b)) < MIN_TEXTURE_MM:
            return -np.inf
        a, b = a - a.mean(), b - b.mean()
        scale = float(np.sqrt((a * a).sum() * (b * b).sum()))
        return float((a * b).sum() / scale) if scale > 0 else -np.inf

    # every other shift first, then the neighbours of the best of those
    scores = {
        (dc, dr): score(dc, dr)
        for dr in range(-reach_r, reach_r + 1, 2)
        for dc in range(-reach_c, reach_c + 1, 2)
    }
    coarse = max(scores, key=scores.get)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            shift = (coarse[0] + dc, coarse[1] + dr)
            if abs(shift[0]) <= reach_c and abs(shift[1]) <= reach_r and shift not in scores:
                scores[shift] = score(*shift)
    best = max(scores, key=scores.get)
    best_score, unmoved = scores[best], scores.get((0, 0), -np.inf)
    return best if best_score - unmoved >= MIN_GAIN else (0, 0)
