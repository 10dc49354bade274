"""The per-pixel features the photometric network reads: the colour change, the same change
averaged over a small box (noise), the background colour, and the normalised pixel position
(the lighting changes across the image). Shading depends on the local slope alone, so the
features stay local: with wider neighbourhoods (to 29 px) the network learned the
calibration ball's size and read a 25 mm sphere 2-5x too deep.
"""

from __future__ import annotations

import numpy as np

from trrg_bt.sensors.photometric.images import box_filter, in_crop, window_around

BOX_WIDTHS_PX = (5,)  # neighbourhood averages (two box passes each): sigma ~2 px
COLOUR_UNIT = 64.0  # colour levels per feature unit before standardisation


def feature_count(box_widths_px: tuple[int, ...]) -> int:
    """How many features `pixel_features` gives a pixel."""
    return 3 * (len(box_widths_px) + 2) + 2


def change_feature_count(box_widths_px: tuple[int, ...]) -> int:
    """How many of a pixel's features come first and are its colour change (the change
    and its averages): zero where the gel is as its background."""
    return 3 * (len(box_widths_px) + 1)


def pixel_features(frame_f, background_f, inside, window, image_shape, box_widths_px) -> np.ndarray:
    """Features of the `inside` pixels of an image window (markers filled), (n, n_f) float32.

    The neighbourhood averages (two passes of a box over the window, reflected at its
    edges) are worked out only as far round the inside pixels as they reach.
    """
    difference = (frame_f - background_f) * (1.0 / COLOUR_UNIT)
    rows, cols = np.nonzero(inside)
    span = (np.array([rows.min(), rows.max()]), np.array([cols.min(), cols.max()]))
    parts = [difference[rows, cols]]
    for width in box_widths_px:
        reach = width // 2
        outer = window_around(*span, 2 * reach, inside.shape)
        inner = window_around(*span, reach, inside.shape)
        once = box_filter(difference[outer], width)
        twice = box_filter(once[in_crop(inner, outer)], width)
        parts.append(twice[rows - inner[0].start, cols - inner[1].start])
    parts.append(background_f[rows, cols] * (1.0 / COLOUR_UNIT))
    n_colour = 3 * len(parts)
    features = np.empty((len(rows), n_colour + 2), dtype=np.float32)
    features[:, :n_colour] = np.concatenate(parts, axis=1)
    features[:, n_colour] = 2.0 * (cols + window[1].start) / max(image_shape[1] - 1, 1) - 1.0
    features[:, n_colour + 1] = 2.0 * (rows + window[0].start) / max(image_shape[0] - 1, 1) - 1.0
    return features
