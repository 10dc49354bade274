"""Where the gel is touched, from the colour change against the background alone: the
photometric model's contact mask, inside which it reads slopes.

The contact is the colour threshold's, grown into the gentle slopes round it (hysteresis):
a more smoothed change above the lower `grow_threshold`, connected to it. Without that,
slopes around the roller (lit by the weaker red and blue bars) fall below the threshold,
and a pen or a card pressed flat came out a third to a half as deep as it is.

A contact too shallow for the threshold anywhere (a pen pinched at 3 N, a card edge at 2 N:
~0.1-0.2 mm, slopes round the roller) can be seeded instead from the change averaged over a
wide box (`shallow_seed`): a broad, weak change stands out of the noise there, which is
fine-grained (sensor noise, a reference a fraction of a pixel off while the roller turns).
The pipeline asks for it last, when the markers do not show the contact either.

Speed (most frames have no contact). The colour-threshold contact is what the whole-image
computation would give, but it is worked out only where a cheap test on the raw images
(`_candidate_boxes`, no marker fill) finds candidates: a frame without any gives an empty
mask at once. Round each candidate both images are filled on a crop wide enough that the
fill there is the whole image's (`marker_fill.fill_reach_px`).
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from trrg_bt.sensors.photometric.images import (
    box_filter,
    box_filter_f32,
    disc,
    grown_window,
    holds,
    in_crop,
    largest_channel,
    mask_bounds,
    to_float,
    window_around,
)
from trrg_bt.sensors.photometric.marker_fill import (
    WindowFill,
    fill_markers,
    fill_reach_px,
    marker_superset,
)

MIN_CONTACT_AREA_PX = 20
SEED_SMOOTHING_PX = 20  # box the signed change is averaged over to seed a shallow contact
SEED_CELL_PX = 4  # the seed is thresholded on a grid this coarse: 16x fewer pixels
SEED_MIN_AREA_PX = 160  # 2.5 mm2 at 8 px/mm: the rolling no-contact noise above the seed
# threshold spans at most ~10 px, a pen at 3 N or a card edge at 2 N 300 or more
GROW_SMOOTHING_PX = 11  # box the signed change is averaged over to grow a contact
GROW_REACH_PX = 24  # how far (3 mm at 8 px/mm) past the thresholded contact it may grow
# The cheap contact test (`_candidate_boxes`): next to marker dots, where the fill's effect
# is only estimated, it thresholds at this share of `contact_threshold`.
_CANDIDATE_RATIO = 0.9
_CANDIDATE_AVERAGE_PX = 13  # the box the change next to dots is averaged over
_CANDIDATE_GROW_PX = 12  # a candidate's box is grown this much to be sure it holds its region
_LARGE_CANDIDATE_PX = 256  # a candidate box this large is likely a contact
_CONTACT_SLACK_PX = 12  # how far past a large candidate's box its contact is allowed for
_CLOSING_REACH_PX = 2  # `_solid_regions`' closing (a 5 px disc) dilates, then erodes, this far
_SMOOTHING_REACH_PX = 2  # and the 5 px box the colour change is smoothed with


class Contact(NamedTuple):
    """The colour-threshold contact, and both images filled round it."""

    mask: np.ndarray  # (H, W) bool
    crop: tuple[slice, slice] | None  # where the filled images are (None: no contact)
    frame: np.ndarray | None  # float32, the frame on `crop`, its markers filled
    background: np.ndarray | None  # the background, likewise


def threshold_contact(
    frame: np.ndarray,
    background: np.ndarray,
    fill: WindowFill,
    contact_threshold: float,
    feature_margin_px: int,
) -> Contact:
    """The colour-threshold contact: the solid regions where the largest channel of
    |frame - background|, both with their markers filled, smoothed over 5 px, exceeds
    `contact_threshold` (colour levels).

    Worked out only round the candidates of `_candidate_boxes` (a cheap test meant to
    find every such region and some more): both images are filled on a crop round each
    group of them, wide enough for the fill there to be the whole image's, and the change
    is thresholded inside the candidates' boxes grown by `_CANDIDATE_GROW_PX` (the
    regions found there are whole). A large candidate, likely a contact, gets a crop
    wide enough for what the caller reads of the filled images round the contact
    (`feature_margin_px`: the features' margin, and the growth's reach before it).
    """
    image_shape, marker_size_px = fill.image_shape, fill.marker_size_px
    fill_reach = fill_reach_px(marker_size_px)
    margin = feature_margin_px
    reach = _CANDIDATE_GROW_PX + _SMOOTHING_REACH_PX + fill_reach  # round a candidate
    # and for the features round the contact in it (most reach a few px past the box)
    wide = max(reach, _CONTACT_SLACK_PX + margin + fill_reach)
    mask = np.zeros(image_shape, bool)
    crops = []
    boxes = _candidate_boxes(frame, background, image_shape, marker_size_px, contact_threshold)
    for box, large in _merged(boxes, wide):
        crop = grown_window(box, wide if large else reach, image_shape)
        frame_f = fill_markers(frame[crop], marker_size_px)
        background_f = fill.background_crop(background, crop)
        zone = grown_window(box, _CANDIDATE_GROW_PX, image_shape)
        # what the smoothing and the closing of the change in the zone look at
        around = _SMOOTHING_REACH_PX + 2 * _CLOSING_REACH_PX
        seen = in_crop(grown_window(zone, around, image_shape), crop)
        change = box_filter(largest_channel(cv2.absdiff(frame_f[seen], background_f[seen])), 5)
        inner = in_crop(in_crop(zone, crop), seen)
        above = np.zeros(change.shape, bool)
        above[inner] = change[inner] > contact_threshold
        found = _solid_regions(above)
        if found.any():
            mask[crop][seen] |= found
            crops.append((crop, frame_f, background_f))
    if not crops:
        return Contact(mask, None, None, None)
    rows, cols = mask_bounds(mask)
    needed = window_around(rows, cols, margin + fill_reach, image_shape)
    for crop, frame_f, background_f in crops:
        if holds(crop, needed):
            return Contact(mask, crop, frame_f, background_f)
    window = window_around(rows, cols, margin, image_shape)
    frame_f = fill.part(frame, window)
    return Contact(mask, window, frame_f, fill.background_part(background, window))


def shallow_seed(
    frame: np.ndarray, background: np.ndarray, seed_threshold: float
) -> np.ndarray | None:
    """Where a contact too shallow for the colour threshold shows (module docstring): the
    regions of at least `SEED_MIN_AREA_PX` where `seed_change` exceeds `seed_threshold`.
    (H, W) bool, or None if there is none."""
    level = seed_change(frame, background)
    above = cv2.compare(level, seed_threshold, cv2.CMP_GT)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(above, connectivity=8)
    cells = SEED_MIN_AREA_PX / SEED_CELL_PX**2
    keep = stats[:, cv2.CC_STAT_AREA] >= cells
    keep[0] = False  # the background
    if not keep.any():
        return None
    cells_kept = keep[labels].view(np.uint8)
    height, width = frame.shape[:2]
    seed = np.repeat(np.repeat(cells_kept, SEED_CELL_PX, axis=0), SEED_CELL_PX, axis=1)
    grown = np.zeros((height, width), bool)
    grown[: seed.shape[0], : seed.shape[1]] = seed[:height, :width].view(bool)
    return grown


def seed_change(frame: np.ndarray, background: np.ndarray) -> np.ndarray:
    """The largest channel of |frame - background| averaged (signed) over a
    `SEED_SMOOTHING_PX` box, sampled at the centre of every `SEED_CELL_PX` cell, float32.

    The markers are left in: they sit alike in both images but where the gel is sheared,
    and the box averages them out; the calibration holds the noise of this same measure.
    """
    if frame.dtype == np.uint8 and background.dtype == np.uint8:
        change = cv2.subtract(frame, background, dtype=cv2.CV_16S)
    else:
        change = cv2.subtract(to_float(frame), to_float(background))
    size = (SEED_SMOOTHING_PX, SEED_SMOOTHING_PX)
    smooth = cv2.boxFilter(change, cv2.CV_32F, size, borderType=cv2.BORDER_REFLECT)
    centre = SEED_CELL_PX // 2
    cells = np.ascontiguousarray(smooth[centre::SEED_CELL_PX, centre::SEED_CELL_PX])
    return largest_channel(cv2.absdiff(cells, np.zeros_like(cells)))


def grow_contact(
    found: Contact,
    frame: np.ndarray,
    background: np.ndarray,
    fill: WindowFill,
    grow_threshold: float,
    feature_margin_px: int,
) -> tuple[np.ndarray, tuple[slice, slice], np.ndarray, np.ndarray]:
    """The thresholded contact (or a `shallow_seed`, with no crop) grown by hysteresis
    (module docstring): the (H, W) mask, and the window round it (reach and
    `feature_margin_px`) with both images' markers filled there."""
    image_shape = fill.image_shape
    strong = found.mask
    rows, cols = mask_bounds(strong)
    reach = window_around(rows, cols, GROW_REACH_PX, image_shape)
    window = window_around(rows, cols, GROW_REACH_PX + feature_margin_px, image_shape)
    exact = grown_window(window, fill_reach_px(fill.marker_size_px), image_shape)
    if found.crop is not None and holds(found.crop, exact):  # filled as the whole image is
        inner = in_crop(window, found.crop)
        frame_f, background_f = found.frame[inner], found.background[inner]
    else:
        frame_f = fill.part(frame, window)
        background_f = fill.background_part(background, window)
    size = (GROW_SMOOTHING_PX, GROW_SMOOTHING_PX)
    change = np.abs(cv2.blur(frame_f - background_f, size)).max(axis=2)
    within = np.zeros(change.shape, bool)
    within[in_crop(reach, window)] = True
    seeds = strong[window]
    weak = ((change > grow_threshold) & within) | seeds
    count, labels = cv2.connectedComponents(weak.view(np.uint8))
    kept = np.zeros(count, bool)  # a lookup per label: several times faster than np.isin
    kept[labels[seeds]] = True
    kept[0] = False
    grown = np.zeros(image_shape, bool)
    grown[window] = _solid_regions(kept[labels]) | seeds
    return grown, window, frame_f, background_f


def _candidate_boxes(
    frame, background, image_shape, marker_size_px, contact_threshold
) -> list[tuple[tuple[slice, slice], bool]]:
    """Boxes that hold every region `threshold_contact` can find, each with whether it
    is large; from the raw images, without filling their markers.

    Away from the marker dots of either image the fill changes neither, so there the
    smoothed change is the exact one, held to the same threshold. On and next to the
    dots (`marker_superset`, a superset of both images' marker masks), the filled
    change is estimated by the change averaged over the gel pixels of a box round them
    (in a large dot's core, the largest such estimate round it), and held to
    `_CANDIDATE_RATIO` of the threshold. The regions are then closed as
    `_solid_regions` closes them, and kept if their box could hold one it keeps.
    """
    if frame.dtype != np.uint8 or background.dtype != np.uint8:
        frame, background = to_float(frame), to_float(background)
    change = largest_channel(cv2.absdiff(frame, background))
    # where the images differ at all (the pipeline's agree outside the gel region)
    col, row, width, height = cv2.boundingRect(
        change if change.dtype == np.uint8 else cv2.compare(change, 0.0, cv2.CMP_GT)
    )
    if width == 0:
        return []
    extent = grown_window(
        (slice(row, row + height), slice(col, col + width)),
        marker_size_px + _CANDIDATE_AVERAGE_PX,
        image_shape,
    )
    change = change[extent]
    spots = marker_superset(cv2.min(frame[extent], background[extent]), marker_size_px)
    off = cv2.bitwise_not(spots)
    weight = box_filter_f32(off, _CANDIDATE_AVERAGE_PX)
    total = box_filter_f32(cv2.copyTo(change, off), _CANDIDATE_AVERAGE_PX)
    estimate = change.copy()
    depth = cv2.CV_8U if change.dtype == np.uint8 else cv2.CV_32F
    cv2.copyTo(cv2.divide(total, weight, scale=255.0, dtype=depth), spots, estimate)
    core = cv2.bitwise_and(spots, cv2.compare(weight, 0.0, cv2.CMP_LE))
    col, row, width, height = cv2.boundingRect(core)
    if width:  # no gel pixel in the box: the largest estimate round
        reach = _CANDIDATE_AVERAGE_PX // 2
        part = grown_window((slice(row, row + height), slice(col, col + width)), reach, core.shape)
        kernel = np.ones((2 * reach + 1, 2 * reach + 1), np.uint8)
        around = cv2.dilate(cv2.copyTo(estimate[part], cv2.bitwise_not(core[part])), kernel)
        estimate[part] = cv2.copyTo(around, core[part], estimate[part].copy())
    smooth = box_filter_f32(estimate, 5)
    above = cv2.compare(smooth, contact_threshold, cv2.CMP_GT)
    near = cv2.dilate(spots, np.ones((5, 5), np.uint8))
    weak = cv2.compare(smooth, _CANDIDATE_RATIO * contact_threshold, cv2.CMP_GT)
    cv2.bitwise_or(above, cv2.bitwise_and(near, weak), dst=above)
    closed = cv2.morphologyEx(above, cv2.MORPH_CLOSE, disc(5))
    contours, _ = cv2.findContours(closed, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    boxes = []
    for contour in contours:
        col, row, width, height = cv2.boundingRect(contour)
        if width * height >= MIN_CONTACT_AREA_PX:
            row += extent[0].start
            col += extent[1].start
            box = (slice(row, row + height), slice(col, col + width))
            boxes.append((box, width * height >= _LARGE_CANDIDATE_PX))
    return boxes


def _solid_regions(mask: np.ndarray) -> np.ndarray:
    """Connected regions of `mask` larger than a speck, with their holes filled."""
    mask_u8 = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, disc(5))
    contours, _ = cv2.findContours(mask_u8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    solid = np.zeros_like(mask_u8)
    big = [c for c in contours if cv2.contourArea(c) >= MIN_CONTACT_AREA_PX]
    cv2.drawContours(solid, big, -1, 1, thickness=cv2.FILLED)
    return solid.astype(bool)


def _merged(boxes, margin_px: int) -> list[tuple[tuple[slice, slice], bool]]:
    """Boxes (with their large flags) merged while they come within `margin_px` of each
    other: one crop each."""
    boxes = list(boxes)
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                (a, large_a), (b, large_b) = boxes[i], boxes[j]
                if all(
                    p.start - margin_px < q.stop + margin_px
                    and q.start - margin_px < p.stop + margin_px
                    for p, q in zip(a, b, strict=True)
                ):
                    union = tuple(
                        slice(min(p.start, q.start), max(p.stop, q.stop))
                        for p, q in zip(a, b, strict=True)
                    )
                    boxes[i] = (union, large_a or large_b)
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return boxes
