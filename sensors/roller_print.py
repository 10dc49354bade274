"""What is printed on the rotor, as published facts the perception may rely on: where the
optical encoder band is and how many bars it has, and the marker grid's pitch."""

from __future__ import annotations

import numpy as np

ENCODER_BAND_MM = (0.6, 4.1)  # arc along the roller from its bottom (-z) end
ENCODER_BITS = 127  # bars around the roller, a maximal-length sequence
MARKER_PITCH_MM = 2.0  # along the roller; around it 5.625 deg (1.96 mm at mid-length)


GEL_RIM_MM = 1.0  # the unwarped image's rim: rows repeated by the reference's sub-pixel shift


def gel_region(visible_mask: np.ndarray, px_per_mm: float) -> np.ndarray:
    """Where an unwarped image shows gel to measure: the visible patch without the encoder
    band (its bars are print, not shading) and without the image's rim."""
    region = np.asarray(visible_mask, bool).copy()
    rim = max(1, round(GEL_RIM_MM * px_per_mm))
    region[:rim], region[-rim:], region[:, -rim:] = False, False, False
    region[:, : encoder_columns(px_per_mm)[1] + rim] = False
    return region


def encoder_columns(px_per_mm: float) -> tuple[int, int]:
    """The band's columns in an unwarped image of `px_per_mm` (bottom end on the left)."""
    return (round(ENCODER_BAND_MM[0] * px_per_mm), round(ENCODER_BAND_MM[1] * px_per_mm))
