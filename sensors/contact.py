"""Contact features of one depth map: where the object touches the roller, how large the
contact is, which way it is elongated (the paper finds a pen's long axis this way).

Works on the unwarped image's grid, which has the same pixel density both ways, so pixel
statistics scale to millimetres on the roller surface by one factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

DEFAULT_CONTACT_DEPTH_MM = 0.04  # indentation that counts as contact: ~5x the depth noise
DEFAULT_MIN_CONTACT_AREA_MM2 = 0.5
# The centroid weighs the depth above this share of the peak: the contact's core. Slopes read
# a little off integrate to a tilt that fills one side of the rim and empties the other; a
# centroid weighted by the whole depth followed it (1.2 mm RMS on the simulated ball
# presses against 0.9 mm weighted above half the peak).
CENTROID_DEPTH_SHARE = 0.5


@dataclass(frozen=True)
class ContactFeatures:
    """The contact region of one frame; `found` False means no contact (other fields 0)."""

    found: bool
    mask: np.ndarray  # H x W bool, the contact region
    centroid_px: tuple[float, float] = (0.0, 0.0)  # (col, row), weighted by the core's depth
    area_mm2: float = 0.0
    # rows: unit major and minor axis, (col, row) components
    axes: np.ndarray = field(default_factory=lambda: np.eye(2))
    axis_lengths_mm: tuple[float, float] = (0.0, 0.0)  # of the equal-moment ellipse
    peak_depth_mm: float = 0.0
    volume_mm3: float = 0.0


def contact_features(
    depth_mm: np.ndarray,
    px_per_mm: float,
    contact_depth_mm: float = DEFAULT_CONTACT_DEPTH_MM,
    min_area_mm2: float = DEFAULT_MIN_CONTACT_AREA_MM2,
) -> ContactFeatures:
    """Contact mask, centroid, area, principal axes (PCA) and volume.

    The mask keeps the connected regions deeper than `contact_depth_mm` whose area is at
    least `min_area_mm2` (smaller specks are noise). The centroid weighs each pixel by its
    depth above `CENTROID_DEPTH_SHARE` of the peak. Axis lengths are those of the ellipse
    with the same second moments as the mask (4 sqrt(eigenvalue)).

    Raises:
        ValueError: a depth map that is not 2-D and finite, or a non-positive scale.
    """
    depth = np.asarray(depth_mm)
    if depth.ndim != 2 or not np.all(np.isfinite(depth)):
        raise ValueError(f"depth_mm must be a finite 2-D map, got shape {depth.shape}")
    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be > 0, got {px_per_mm}")
    mm2_per_px = 1.0 / px_per_mm**2
    above = (depth > contact_depth_mm).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(above, connectivity=8)
    kept = stats[:, cv2.CC_STAT_AREA] * mm2_per_px >= min_area_mm2
    kept[0] = False  # the background
    if not kept.any():
        return ContactFeatures(False, np.zeros(depth.shape, bool))
    mask = kept[labels]  # a lookup per label: several times faster than np.isin
    rows, cols = np.nonzero(mask)
    weights = depth[rows, cols].astype(float)
    total = weights.sum()
    core = np.maximum(weights - CENTROID_DEPTH_SHARE * weights.max(), 0.0)
    if not core.any():  # a flat contact: every pixel at the peak
        core = weights
    col_c, row_c = float(cols @ core / core.sum()), float(rows @ core / core.sum())
    offsets = np.stack([cols, rows]).astype(float)
    offsets -= offsets.mean(axis=1, keepdims=True)
    covariance = offsets @ offsets.T / (rows.size - 1) if rows.size > 1 else np.zeros((2, 2))
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    order = eigenvalues.argsort()[::-1]
    eigenvalues = np.clip(eigenvalues[order], 0.0, None)
    axes = eigenvectors[:, order].T
    axes = axes * np.where(axes[:, :1] < 0, -1.0, 1.0)  # major axis points towards +col
    lengths = tuple(4.0 * math.sqrt(ev) / px_per_mm for ev in eigenvalues)
    return ContactFeatures(
        found=True,
        mask=mask,
        centroid_px=(col_c, row_c),
        area_mm2=float(rows.size * mm2_per_px),
        axes=axes,
        axis_lengths_mm=(lengths[0], lengths[1]),
        peak_depth_mm=float(weights.max()),
        volume_mm3=float(total * mm2_per_px),
    )


DEFAULT_LOADED_MARKER_PX = 0.5  # displacement that marks a loaded marker: ~5x tracking noise
DEFAULT_MIN_LOADED_MARKERS = 4


def contact_from_markers(
    reference_px: np.ndarray,
    displacement_px: np.ndarray,
    shape: tuple[int, int],
    px_per_mm: float,
    marker_pitch_mm: float,
    loaded_px: float = DEFAULT_LOADED_MARKER_PX,
    min_markers: int = DEFAULT_MIN_LOADED_MARKERS,
) -> ContactFeatures:
    """A contact seen only in the marker field: a light, sliding touch shades the gel too
    little to show in the depth map but drags the markers under it.

    The loaded markers (displaced more than `loaded_px`) that lie together (within three
    pitches of their median) make the contact: a disc of one pitch round each, weighted
    by displacement for the centroid. Fewer than `min_markers` is no contact.
    """
    reference = np.asarray(reference_px, float).reshape(-1, 2)
    magnitude = np.linalg.norm(np.asarray(displacement_px, float).reshape(-1, 2), axis=1)
    loaded = np.flatnonzero(np.isfinite(magnitude) & (magnitude > loaded_px))
    empty = ContactFeatures(False, np.zeros(shape, bool))
    if loaded.size < min_markers:
        return empty
    pitch_px = marker_pitch_mm * px_per_mm
    centre = np.median(reference[loaded], axis=0)
    loaded = loaded[np.linalg.norm(reference[loaded] - centre, axis=1) < 3 * pitch_px]
    if loaded.size < min_markers:
        return empty
    mask = np.zeros(shape, np.uint8)
    for col, row in np.round(reference[loaded]).astype(int):
        cv2.circle(mask, (int(col), int(row)), max(1, round(pitch_px)), 1, -1)
    features = contact_features(mask.astype(float), px_per_mm, contact_depth_mm=0.5)
    weights = magnitude[loaded]
    centroid = tuple(float(v) for v in weights @ reference[loaded] / weights.sum())
    return ContactFeatures(
        found=features.found,
        mask=features.mask,
        centroid_px=(centroid[0], centroid[1]),
        area_mm2=features.area_mm2,
        axes=features.axes,
        axis_lengths_mm=features.axis_lengths_mm,
    )
