"""Shear and torsion from the marker displacement field, the gel's tangential load.

Markers printed on the gel move with its surface; their mean displacement over the
contact, times the gel's calibrated shear stiffness, is the tangential force, and their
moment about the contact centre the torsion (paper, Marker Tracking; Fig. 8B).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

DEFAULT_REGION_MARGIN_MM = 0.0  # markers this far outside the contact still count
MIN_CONTACT_MARKERS = 4  # a smaller contact is measured by the markers nearest its centre


@dataclass(frozen=True)
class ShearFeatures:
    """Mean marker displacement (mm: x along the roller, y around it, +v) and its moment
    about the contact centre (mm^2), over `markers_used` markers."""

    shear_mm: tuple[float, float]
    moment_mm2: float
    markers_used: int


def shear_features(
    reference_px: np.ndarray,
    displacement_px: np.ndarray,
    px_per_mm: float,
    contact_mask: np.ndarray | None = None,
    centroid_px: tuple[float, float] | None = None,
    region_margin_mm: float = DEFAULT_REGION_MARGIN_MM,
    core_radius_mm: float | None = None,
) -> ShearFeatures:
    """Average the displacement of the markers at `reference_px` (N x 2, unwarped (col, row)).

    With a contact mask, only markers inside the mask grown by `region_margin_mm` count
    (the gel far from the contact carries no load, only noise), or, if fewer than
    `MIN_CONTACT_MARKERS` are, the ones nearest the contact's centre (a ball's contact may
    hold one or two); without a mask, all do. With `core_radius_mm` and a centroid, only
    the mask's markers within that distance of the centroid count: the loaded core, the
    same size whatever the contact's shape, so that a long strip and a small dot of equal
    load read alike. Unwarped rows run towards -v, hence the sign of y.

    Raises:
        ValueError: shapes that do not match, or a non-positive scale.
    """
    reference = np.asarray(reference_px, float).reshape(-1, 2)
    displacement = np.asarray(displacement_px, float).reshape(-1, 2)
    if reference.shape != displacement.shape:
        raise ValueError(
            f"reference_px {reference.shape} and displacement_px {displacement.shape} differ"
        )
    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be > 0, got {px_per_mm}")
    use = np.isfinite(displacement).all(axis=1)
    if contact_mask is not None and contact_mask.any():
        region = contact_mask.astype(bool)
        grow = round(region_margin_mm * px_per_mm)
        if grow > 0:
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1))
            region = cv2.dilate(region.astype(np.uint8), kernel).astype(bool)
        cols = np.clip(np.round(reference[:, 0]).astype(int), 0, region.shape[1] - 1)
        rows = np.clip(np.round(reference[:, 1]).astype(int), 0, region.shape[0] - 1)
        inside = use & region[rows, cols]
        if core_radius_mm is not None and centroid_px is not None:
            near = np.linalg.norm(reference - np.asarray(centroid_px), axis=1)
            inside &= near <= core_radius_mm * px_per_mm
        if inside.sum() < MIN_CONTACT_MARKERS:
            centre = np.asarray(centroid_px if centroid_px is not None else _mask_centre(region))
            distance = np.where(use, np.linalg.norm(reference - centre, axis=1), np.inf)
            nearest = np.argsort(distance)[:MIN_CONTACT_MARKERS]
            inside = np.zeros_like(use)
            inside[nearest[np.isfinite(distance[nearest])]] = True
        use = inside
    if not use.any():
        return ShearFeatures((0.0, 0.0), 0.0, 0)
    d_mm = displacement[use] * np.array([1.0, -1.0]) / px_per_mm
    mean = d_mm.mean(axis=0)
    centre = reference[use].mean(axis=0) if centroid_px is None else np.asarray(centroid_px)
    r_mm = (reference[use] - centre) * np.array([1.0, -1.0]) / px_per_mm
    moment = float(np.mean(r_mm[:, 0] * d_mm[:, 1] - r_mm[:, 1] * d_mm[:, 0]))
    return ShearFeatures((float(mean[0]), float(mean[1])), moment, int(use.sum()))


def _mask_centre(mask: np.ndarray) -> tuple[float, float]:
    rows, cols = np.nonzero(mask)
    return float(cols.mean()), float(rows.mean())
