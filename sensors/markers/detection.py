"""Finding the gel's black markers in an unwarped tactile image: each pixel's darkness
against the local gel brightness, grouped into blobs kept by size and shape, with
settings from the gel's measured `MarkerGeometry` or this hand's defaults."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from trrg_bt.sensors.markers.geometry import MarkerGeometry

# Detection defaults, for unwarped images at 8 px/mm: markers 0.7 mm across (~5.6 px,
# ~25 px of area), 2 mm apart (~16 px); encoder bars 0.8 mm x 3.5 mm (~180 px).
DEFAULT_MIN_AREA_PX = 6
DEFAULT_MAX_AREA_PX = 90
DEFAULT_DARKNESS_THRESHOLD = 0.3
DEFAULT_BACKGROUND_PX = 15
DEFAULT_MAX_ELONGATION = 2.0
DEFAULT_MIN_FILL = 0.45
# Settings from a measured geometry (MarkerGeometry.detection_settings).
_MIN_BLOB_PX = 2  # fewer pixels above the threshold: noise, whatever the markers' size
_MIN_AREA_PER_DISC = 0.25
_MAX_AREA_PER_DISC = 3.6
_THRESHOLD_PER_DARKNESS = 1 / 3
BACKGROUND_PER_DIAMETER = 2.7
_MIN_LIT = 0.03  # local brightness below this share of the brightest: not lit gel
_HALF_SIZE_BACKGROUNDS = 4  # images this many closings across get B at half resolution


def detect(
    image: np.ndarray,
    *,
    geometry: MarkerGeometry | None = None,
    min_area_px: float | None = None,
    max_area_px: float | None = None,
    darkness_threshold: float | None = None,
    background_px: int | None = None,
    max_elongation: float = DEFAULT_MAX_ELONGATION,
    min_fill: float = DEFAULT_MIN_FILL,
    mask: np.ndarray | None = None,
    reject_border: bool = True,
) -> np.ndarray:
    """Sub-pixel centres of the dark round markers in an unwarped tactile image.

    Each pixel's darkness is 1 - I / B, with I the summed channels and B the local gel
    brightness: a square morphological closing wider than a marker (it fills them in), so
    the coloured light gradients and indentation shading divide out. Pixels darker than
    `darkness_threshold` are grouped into 8-connected blobs; blobs with the wrong area, too
    elongated (second moments) or filling too little of their box are dropped (encoder
    bars, creases, noise), and so are blobs touching the image edge or the edge of the
    mask (their centre would be biased). Each kept blob's centre is the darkness-weighted
    mean over the blob grown by one pixel.

    Args:
        image: H x W x 3 RGB (or BGR: channels are summed) or H x W gray, any scale
            (uint8, uint16 or float).
        geometry: the gel's markers as calibration measured them; the four settings below
            that are not given come from it (`MarkerGeometry.detection_settings`), or, with
            no geometry, from this hand's markers (the DEFAULT_ constants: 0.7 mm at 8 px/mm).
        min_area_px, max_area_px: blob area range in pixels above the threshold.
        darkness_threshold: 0..1; marker ink is ~0.9 dark against the coating.
        background_px: closing diameter; must exceed the marker diameter.
        max_elongation: largest ratio of the blob's principal axes.
        min_fill: smallest blob area / bounding-box area (a disc fills 0.79).
        mask: H x W bool, where to look (True = look); None looks everywhere.
        reject_border: drop blobs that touch the image edge or the mask's edge.

    Returns:
        (N, 2) float64 (col, row) centres, in raster order of each blob's first pixel.

    Raises:
        ValueError: if the image has the wrong shape, holds NaN or inf, or the mask does
            not match it.
    """
    settings = _settings(geometry, min_area_px, max_area_px, darkness_threshold, background_px)
    image, mask = checked_image(image, mask, settings["background_px"])
    if image.size == 0:
        return np.zeros((0, 2))
    darkness = darkness_image(summed_channels(image), int(settings["background_px"]))
    return blob_centres(darkness, settings, max_elongation, min_fill, mask, reject_border)


def _settings(geometry, min_area_px, max_area_px, darkness_threshold, background_px) -> dict:
    """The detection settings given, the rest from the geometry (or the defaults)."""
    if geometry is None:
        base = {
            "min_area_px": DEFAULT_MIN_AREA_PX,
            "max_area_px": DEFAULT_MAX_AREA_PX,
            "darkness_threshold": DEFAULT_DARKNESS_THRESHOLD,
            "background_px": DEFAULT_BACKGROUND_PX,
        }
    else:
        base = geometry.detection_settings()
    given = {
        "min_area_px": min_area_px,
        "max_area_px": max_area_px,
        "darkness_threshold": darkness_threshold,
        "background_px": background_px,
    }
    return {key: base[key] if value is None else value for key, value in given.items()}


def settings_for_markers(diameter_px: float, darkness: float) -> dict[str, float]:
    disc_px = math.pi / 4 * diameter_px**2
    return {
        "min_area_px": max(_MIN_BLOB_PX, _MIN_AREA_PER_DISC * disc_px),
        "max_area_px": _MAX_AREA_PER_DISC * disc_px,
        "darkness_threshold": darkness * _THRESHOLD_PER_DARKNESS,
        "background_px": max(3, round(BACKGROUND_PER_DIAMETER * diameter_px) | 1),
    }


def checked_image(image, mask, background_px):
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"image must be H x W x 3 or H x W, got shape {image.shape}")
    if image.size == 0:
        return image, mask
    if image.dtype.kind == "f" and not np.all(np.isfinite(image)):
        raise ValueError("image holds NaN or inf pixels; detect() needs finite intensities")
    if image.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        image = image.astype(np.float32)
    if background_px < 3:
        raise ValueError(f"background_px must be >= 3, got {background_px}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != image.shape[:2]:
            raise ValueError(f"mask shape {mask.shape} does not match image {image.shape[:2]}")
    return image, mask


def blob_centres(darkness, settings, max_elongation, min_fill, mask, reject_border):
    """The kept blobs' darkness-weighted centres (detect's second half)."""
    height, width = darkness.shape
    min_area_px, max_area_px = settings["min_area_px"], settings["max_area_px"]
    binary = darkness > settings["darkness_threshold"]
    if mask is not None:
        binary &= mask
    # 16-bit labels when they cannot run out (8-connected blobs are at least 2 px apart)
    small = ((height + 1) // 2) * ((width + 1) // 2) < np.iinfo(np.uint16).max
    n_labels, labels, stats, centroids = cv2.connectedComponentsWithStats(
        binary.view(np.uint8), connectivity=8, ltype=cv2.CV_16U if small else cv2.CV_32S
    )
    left, top = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    box_w, box_h = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
    area = stats[:, cv2.CC_STAT_AREA]
    keep = (area >= min_area_px) & (area <= max_area_px) & (area >= min_fill * box_w * box_h)
    pixel = np.flatnonzero(binary)
    label = labels.ravel()[pixel]
    if reject_border:
        keep &= (left > 0) & (top > 0) & (left + box_w < width) & (top + box_h < height)
        if mask is not None:  # and those the mask cuts (pixels on its rim)
            inner = cv2.erode(mask.view(np.uint8), np.ones((3, 3), np.uint8))
            keep[label[inner.ravel()[pixel] == 0]] = False
    keep[0] = False  # the background
    if not keep.any():
        return np.zeros((0, 2))

    # Shape: the blob's second moments.
    row = pixel // width
    col = (pixel - row * width).astype(np.float64)
    row = row.astype(np.float64)
    count = np.maximum(area, 1).astype(np.float64)
    mean_x, mean_y = centroids[:, 0], centroids[:, 1]  # the blobs' mean col and row
    var_x = np.bincount(label, col * col, n_labels) / count - mean_x**2
    var_y = np.bincount(label, row * row, n_labels) / count - mean_y**2
    cov = np.bincount(label, col * row, n_labels) / count - mean_x * mean_y
    half_gap = np.sqrt(((var_x - var_y) / 2) ** 2 + cov**2)
    major = (var_x + var_y) / 2 + half_gap
    minor = np.maximum((var_x + var_y) / 2 - half_gap, 1e-3)
    keep &= major <= max_elongation**2 * minor
    if not keep.any():
        return np.zeros((0, 2))

    # Centre: darkness-weighted over the kept blobs grown by one pixel (where two grown
    # blobs meet, the later label takes the pixel).
    kept_labels = np.zeros(labels.shape, np.uint16 if small else np.float32)
    kept_labels.ravel()[pixel] = np.where(keep[label], label, 0)
    grown = cv2.dilate(kept_labels, np.ones((3, 3), np.uint8)).ravel()
    pixel = np.flatnonzero(grown != 0)
    label = grown[pixel].astype(np.int64)
    weight = np.clip(darkness.ravel()[pixel], 0.0, 1.0).astype(np.float64)
    row = pixel // width
    col = pixel - row * width
    total = np.bincount(label, weight, n_labels)
    centre_x = np.bincount(label, weight * col, n_labels)
    centre_y = np.bincount(label, weight * row, n_labels)
    kept = np.flatnonzero(keep & (total > 0))
    return np.column_stack([centre_x[kept] / total[kept], centre_y[kept] / total[kept]])


def summed_channels(image: np.ndarray) -> np.ndarray:
    """The channels' sum (or the gray image) as float32."""
    if image.ndim == 2:
        return image.astype(np.float32)
    if image.dtype == np.uint8:  # sums of small integers: exact whatever the order
        first, second, third = cv2.split(image)
        return cv2.add(cv2.add(first, second, dtype=cv2.CV_32F), third, dtype=cv2.CV_32F)
    gray = cv2.add(image[..., 0], image[..., 1], dtype=cv2.CV_32F)
    return cv2.add(gray, image[..., 2].astype(np.float32), dtype=cv2.CV_32F)


def darkness_image(gray: np.ndarray, background_px: int) -> np.ndarray:
    """1 - I / B with B the closing of the lightly smoothed image (markers filled in),
    blurred; 0 where B is unlit.

    B is smooth on the scale of a marker, so on images much larger than the closing it is
    worked out at half resolution (2 x 2 means, the closing and blur halved) and brought
    back bilinearly: marker centres move by ~0.002 px (median; under 0.1 px), at a
    quarter of the cost.
    """
    height, width = gray.shape
    if min(height, width) >= _HALF_SIZE_BACKGROUNDS * background_px:
        background = _half_resolution_background(gray, background_px)
    else:
        kernel = np.ones((background_px, background_px), np.uint8)  # square: separable
        smooth = cv2.GaussianBlur(gray, (0, 0), 1.0)
        background = cv2.morphologyEx(smooth, cv2.MORPH_CLOSE, kernel)
        background = cv2.GaussianBlur(background, (0, 0), background_px / 6)
    unlit = cv2.compare(background, _MIN_LIT * float(background.max()), cv2.CMP_LE)
    darkness = cv2.subtract(1.0, cv2.divide(gray, background))
    darkness[unlit.view(bool)] = 0.0
    return darkness


def _half_resolution_background(gray: np.ndarray, background_px: int) -> np.ndarray:
    """`darkness_image`'s B from the image's 2 x 2 means (an odd last row or column repeats the
    one before it)."""
    height, width = gray.shape
    even = (height - height % 2, width - width % 2)
    small = cv2.resize(
        gray[: even[0], : even[1]], (even[1] // 2, even[0] // 2), interpolation=cv2.INTER_AREA
    )
    small = cv2.GaussianBlur(small, (0, 0), 0.5)
    size = background_px // 2 | 1
    small = cv2.morphologyEx(small, cv2.MORPH_CLOSE, np.ones((size, size), np.uint8))
    small = cv2.GaussianBlur(small, (0, 0), background_px / 12)
    background = cv2.resize(small, (even[1], even[0]), interpolation=cv2.INTER_LINEAR)
    if even != (height, width):
        background = cv2.copyMakeBorder(
            background, 0, height - even[0], 0, width - even[1], cv2.BORDER_REPLICATE
        )
    return background
