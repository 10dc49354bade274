"""A stacked depth map made legible: the broad press of the object's face taken off, the
edges of its relief sharpened, the result scaled to 8 bits."""

from __future__ import annotations

import cv2
import numpy as np

BACKGROUND_MM = 1.0  # features broader than this are the face's press, not its relief
SHARPEN_SIGMA_MM = 0.25
SHARPEN_AMOUNT = 1.0
WHITE_PERCENTILE = 99.5  # of the relief's pixels above zero: drawn white


def relief_mm(depth_mm: np.ndarray, px_per_mm: float, background_mm: float = BACKGROUND_MM):
    """What stands proud of the face: depth less its local lower envelope (a grey opening
    as wide as the broadest stroke, then smoothed), never below 0."""
    if background_mm <= 0:
        raise ValueError(f"background_mm must be > 0, got {background_mm}")
    size = max(3, 2 * round(background_mm * px_per_mm) + 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    depth = np.asarray(depth_mm, np.float32)
    floor = cv2.morphologyEx(depth, cv2.MORPH_OPEN, kernel)
    floor = cv2.GaussianBlur(floor, (0, 0), size / 4)
    return np.maximum(depth - floor, 0.0)


def sharpen(
    image: np.ndarray,
    px_per_mm: float,
    sigma_mm: float = SHARPEN_SIGMA_MM,
    amount: float = SHARPEN_AMOUNT,
) -> np.ndarray:
    """Unsharp masking: the image plus `amount` times itself less its Gaussian blur."""
    values = np.asarray(image, np.float32)
    blurred = cv2.GaussianBlur(values, (0, 0), max(sigma_mm * px_per_mm, 0.5))
    return np.maximum(values + amount * (values - blurred), 0.0)


def to_grey(values: np.ndarray, white_percentile: float = WHITE_PERCENTILE) -> np.ndarray:
    """0 black, the `white_percentile` of the positive values white, 8 bits."""
    values = np.asarray(values, float)
    positive = values[values > 0]
    white = float(np.percentile(positive, white_percentile)) if positive.size else 1.0
    return np.clip(values / max(white, 1e-9) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def legible_relief(depth_mm: np.ndarray, px_per_mm: float, background_mm: float = BACKGROUND_MM):
    """The stacked depth as an 8-bit picture of its relief, sharpened (the paper's Fig. 5C)."""
    return to_grey(sharpen(relief_mm(depth_mm, px_per_mm, background_mm), px_per_mm))
