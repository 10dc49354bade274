"""The printed markers hide the surface under them: their pixels in a stacked scan are
filled by interpolation from the pixels round them."""

from __future__ import annotations

import cv2
import numpy as np

FILL_RADIUS_PX = 4  # how far round a hidden pixel the interpolation looks
MASK_GROWTH_PX = 1  # the marker discs are grown by this much: their dark rims go too


def fill_markers(image: np.ndarray, marker_mask: np.ndarray) -> np.ndarray:
    """`image` (uint8 grey or colour, or a float map) with the pixels of `marker_mask`
    interpolated from their neighbours (Telea's fast marching, `cv2.inpaint`).

    Raises:
        ValueError: a mask of another size than the image.
    """
    if marker_mask.shape != image.shape[:2]:
        raise ValueError(f"marker mask {marker_mask.shape} does not fit image {image.shape[:2]}")
    mask = marker_mask.astype(np.uint8)
    if MASK_GROWTH_PX:
        size = 2 * MASK_GROWTH_PX + 1
        mask = cv2.dilate(mask, np.ones((size, size), np.uint8))
    if not mask.any():
        return image.copy()
    if image.dtype == np.uint8:
        return cv2.inpaint(image, mask, FILL_RADIUS_PX, cv2.INPAINT_TELEA)
    values = np.asarray(image, np.float32)
    return cv2.inpaint(values, mask, FILL_RADIUS_PX, cv2.INPAINT_TELEA).astype(image.dtype)
