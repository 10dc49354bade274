"""A `PhotometricModel` fitted from presses of a ball of known radius: the ball's cap
labels every contact pixel's slopes (`ball_press`), the network learns them from the
pixels' features (and, from a sample of the gel far from each press, that a flat gel has
none), and the contact thresholds are set above the noise far from the presses.

Marker dots carry no shading: their pixels are left out of the samples and filled from
their neighbours before the features are computed (`marker_fill.py`).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from trrg_bt.sensors.photometric.ball_press import ball_press
from trrg_bt.sensors.photometric.contact_mask import GROW_SMOOTHING_PX, SEED_CELL_PX, seed_change
from trrg_bt.sensors.photometric.features import BOX_WIDTHS_PX, pixel_features
from trrg_bt.sensors.photometric.images import (
    as_float_image,
    box_filter,
    disc,
    largest_channel,
    mask_bounds,
    window_around,
)
from trrg_bt.sensors.photometric.marker_fill import (
    DEFAULT_MARKER_SIZE_PX,
    fill_markers,
    marker_mask,
)
from trrg_bt.sensors.photometric.model import PhotometricModel
from trrg_bt.sensors.photometric.network import train

CONTACT_THRESHOLD_FLOOR = 8.0  # colour levels; never threshold below the noise of a good camera
GROW_THRESHOLD_FLOOR = 3.0  # colour levels of the smoothed change
SEED_THRESHOLD_FLOOR = 2.5  # colour levels of the widely smoothed change
# The seed threshold over the presses' noise far from them (markers filled, as for the other
# thresholds): the seed is read with the markers in, and a turning roller's reference sits a
# fraction of a pixel off; both roughly double the widely smoothed noise.
SEED_NOISE_FACTOR = 2.0


def calibrate(
    background: np.ndarray,
    frames: Sequence[np.ndarray] | np.ndarray,
    centers_px: Sequence[tuple[float, float]] | np.ndarray,
    radii_px: Sequence[float] | np.ndarray,
    ball_radius_mm: float,
    mm_per_px: float,
    *,
    hidden_units: int = 24,
    epochs: int = 300,
    max_samples: int = 100_000,
    seed: int = 0,
    marker_size_px: int = DEFAULT_MARKER_SIZE_PX,
) -> PhotometricModel:
    """Learn colour -> slope from ball presses with known contact circles.

    Args:
        background: the no-contact image, (H, W, 3).
        frames: one image per press, each (H, W, 3).
        centers_px: contact circle centre of each press, (col, row) pixels.
        radii_px: contact circle radius of each press, pixels.
        ball_radius_mm: radius of the pressed ball.
        mm_per_px: image scale on the gel surface.
        hidden_units, epochs, max_samples, seed: network size and training (deterministic for
            a given seed); samples are drawn evenly from all contact pixels. A few presses
            give only ~10^4 pixels: at 20 epochs the network still read slopes around the
            roller at half their size.
        marker_size_px: upper bound on the diameter of a marker dot.

    Raises:
        ValueError: for images of mismatched shape or unsupported type, counts that disagree,
            non-positive scales, or a contact radius not smaller than the ball radius.
    """
    background_f = as_float_image(background, "background")
    image_shape = background_f.shape[:2]
    frames = list(frames)
    centers = np.asarray(centers_px, dtype=float)
    radii = np.asarray(radii_px, dtype=float)
    if not frames:
        raise ValueError("need at least one press frame")
    if centers.shape != (len(frames), 2) or radii.shape != (len(frames),):
        raise ValueError(
            f"need one (col, row) centre and one radius per frame: {len(frames)} frames,"
            f" centres of shape {centers.shape}, radii of shape {radii.shape}"
        )
    background_markers = marker_mask(background_f, marker_size_px)
    background_f = fill_markers(background_f, marker_size_px)
    feature_rows, slope_rows, outside_change, outside_smoothed, outside_wide = [], [], [], [], []
    for k, frame in enumerate(frames):
        frame_f = as_float_image(frame, f"frames[{k}]")
        if frame_f.shape != background_f.shape:
            raise ValueError(
                f"frames[{k}] has shape {frame_f.shape} but the background {background_f.shape}"
            )
        try:
            press = ball_press(image_shape, centers[k], radii[k], ball_radius_mm, mm_per_px)
        except ValueError as error:
            raise ValueError(f"press {k}: {error}") from error
        frame_markers = marker_mask(frame_f, marker_size_px)
        usable = press.contact & ~frame_markers & ~background_markers
        filled = fill_markers(frame_f, marker_size_px)
        if not usable.any():
            raise ValueError(
                f"press {k}: the contact circle at (col, row) {tuple(centers[k])} px, radius"
                f" {radii[k]:g} px has no marker-free pixel inside the"
                f" {image_shape[0]}x{image_shape[1]} px image"
            )
        rows, cols = mask_bounds(press.contact)
        window = window_around(rows, cols, max(BOX_WIDTHS_PX), image_shape)
        features = pixel_features(
            filled[window], background_f[window], usable[window], window, image_shape, BOX_WIDTHS_PX
        )
        feature_rows.append(features)
        slope_rows.append(np.stack([press.slope_x[usable], press.slope_y[usable]], axis=1))
        far = ~cv2.dilate(press.contact.astype(np.uint8), disc(2 * radii[k])).astype(bool)
        flat = _flat_sample(far & ~frame_markers & ~background_markers, usable)
        if flat.any():  # the gel far from the press has no slope: taught so, not extrapolated
            whole = (slice(0, image_shape[0]), slice(0, image_shape[1]))
            feature_rows.append(
                pixel_features(filled, background_f, flat, whole, image_shape, BOX_WIDTHS_PX)
            )
            slope_rows.append(np.zeros((int(flat.sum()), 2)))
        outside_change.append(box_filter(largest_channel(np.abs(filled - background_f)), 5)[far])
        smoothed = cv2.blur(filled - background_f, (GROW_SMOOTHING_PX, GROW_SMOOTHING_PX))
        outside_smoothed.append(np.abs(smoothed).max(axis=2)[far])
        centre = SEED_CELL_PX // 2
        far_cells = far[centre::SEED_CELL_PX, centre::SEED_CELL_PX]
        outside_wide.append(seed_change(filled, background_f)[far_cells])
    features = np.concatenate(feature_rows)
    slopes = np.concatenate(slope_rows)
    rng = np.random.default_rng(seed)
    if len(features) > max_samples:
        keep = rng.choice(len(features), max_samples, replace=False)
        features, slopes = features[keep], slopes[keep]
    feature_mean = features.mean(axis=0)
    feature_scale = features.std(axis=0) + 1e-6
    weights = train((features - feature_mean) / feature_scale, slopes, hidden_units, epochs, rng)
    # Fold the standardisation into the first layer: the model takes raw features.
    weights[0] = weights[0] / feature_scale[:, None]
    weights[1] = weights[1] - feature_mean @ weights[0]
    # the noise far from each press, typical over the presses: a deep press's rim or a roller
    # pushed back shows in a few of them
    noise_level = float(np.median([np.percentile(o, 99.5) for o in outside_change]))
    smoothed_noise = float(np.median([np.percentile(o, 99.5) for o in outside_smoothed]))
    # the 99th percentile: at the 99.5th, the far rim of the gel, bulging under the deeper
    # presses, set roller B's seed twice as high as A's
    wide_noise = float(np.median([np.percentile(o, 99.0) for o in outside_wide]))
    return PhotometricModel(
        image_shape=image_shape,
        mm_per_px=float(mm_per_px),
        contact_threshold=max(CONTACT_THRESHOLD_FLOOR, 1.5 * noise_level),
        grow_threshold=max(GROW_THRESHOLD_FLOOR, 1.5 * smoothed_noise),
        seed_threshold=max(SEED_THRESHOLD_FLOOR, SEED_NOISE_FACTOR * wide_noise),
        marker_size_px=int(marker_size_px),
        box_widths_px=BOX_WIDTHS_PX,
        weights=tuple(w.astype(np.float32) for w in weights),
    )


def _flat_sample(flat: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Pixels of `flat` on an even grid, about a quarter as many as `contact` has. Fitted on
    contact pixels alone, the network read slopes of up to 0.05 on an unchanged gel (a pen
    at rest felt 2 deg tilted on one simulated roller), which taking its unchanged reading
    off every slope then turned into errors wherever it had extrapolated."""
    step = max(1, int(np.sqrt(flat.sum() / max(1.0, 0.25 * contact.sum()))))
    grid = np.zeros_like(flat)
    grid[step // 2 :: step, step // 2 :: step] = True
    return flat & grid
