"""Frames of a roller travelling over a surface stacked, in time order, into one image of
it: each frame's band round the contact line is placed where the roller's angle says the
surface has moved (one row per `dv` of roller angle), then nudged to where it best matches
what the frames before it saw (normalised cross-correlation over a few rows). The match is
made on the relief alone (the depth less its broad press): the press of a flat face stays
at the contact line while the surface moves, and would pull every frame back."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.sensors.scan.patch_grid import PatchGrid
from trrg_bt.sensors.scan.samples import BAND_HALF_WIDTH_MM, ScanSample
from trrg_bt.sensors.scan.sharpening import relief_mm

REFINE_ROWS = 2  # per frame, cross-correlation searches this many rows either side of the
# roller's word (from the frame before's place: a roller that slips or misreads by a few
# per cent is followed)
MIN_TEXTURE_MM = 0.06  # relief that varies less than this is noise: nothing to match
MIN_OVERLAP_PX = 200  # pixels seen both in the band and by the frames before
MARKER_RADIUS_PX = 3.5  # a printed marker's disc in the unwarped image (5.5 px across)


@dataclass(frozen=True)
class StackedScan:
    """The stacked surface, rows along the roller's travel (the direction a positive roller
    speed moves the surface, -v, downwards), columns along the roller as in the frames.

    `depth_mm`: the deepest indentation any frame felt at each surface point; `colour`:
    the frames' mean unwarped pixels (markers included), None without images; `coverage`:
    how many frames saw each pixel; `marker_mask`: pixels under a printed marker;
    `rows_px`: each sample's placement (canvas row of the band's first row);
    `refinement_px`: what cross-correlation added to the roller angle's placement.
    """

    depth_mm: np.ndarray
    colour: np.ndarray | None
    coverage: np.ndarray
    marker_mask: np.ndarray
    rows_px: np.ndarray
    refinement_px: np.ndarray
    px_per_mm_u: float
    px_per_mm_v: float


def stack_strip(
    samples: Sequence[ScanSample],
    geometry: RollerGeometry | None = None,
    band_half_width_mm: float = BAND_HALF_WIDTH_MM,
    refine_rows: int = REFINE_ROWS,
) -> StackedScan:
    """Stack `samples` (time order) into one image of the surface they rolled over.

    Raises:
        ValueError: no samples, or frames of different sizes.
    """
    if not samples:
        raise ValueError("a scan needs at least one tactile frame")
    shape = samples[0].patch_shape
    if any(s.patch_shape != shape for s in samples):
        raise ValueError("the scan's frames are not all the same size")
    if band_half_width_mm <= 0:
        raise ValueError(f"band_half_width_mm must be > 0, got {band_half_width_mm}")
    grid = PatchGrid(shape[0], shape[1], geometry or RollerGeometry())
    first, last = grid.band_rows(band_half_width_mm)
    # a roller turned by dv moves its surface one row towards -v (down the image); the
    # canvas keeps the surface still, so each frame goes up by the rows its roller turned
    # since the frame before, from where that one was placed (so a nudge carries on)
    angles = np.array([s.roller_angle_rad for s in samples])
    steps_rows = np.diff(angles, prepend=angles[0]) / grid.dv_rad
    travel = np.cumsum(steps_rows)
    slack = refine_rows * len(samples)  # the most the nudges can add up to
    top = math.floor(float(np.min(first - travel))) - slack - 1
    bottom = math.ceil(float(np.max(last - travel))) + slack + 2
    canvas = _Canvas(bottom - top, grid.cols, samples[0].unwarped is not None)
    rows_px, refinement_px = [], []
    row = float(first - top)
    for sample, step in zip(samples, steps_rows, strict=True):
        band = sample.depth_rows(first, last).astype(np.float32)
        relief = relief_mm(band, grid.px_per_mm_v).astype(np.float32)
        row -= step
        nudge = canvas.best_nudge(relief, row, refine_rows) if refine_rows else 0.0
        row += nudge
        canvas.add(sample, band, relief, first, last, row)
        rows_px.append(row)
        refinement_px.append(nudge)
    used = np.nonzero(canvas.count.any(axis=1))[0]
    canvas.crop(int(used.min()), int(used.max()) + 1)
    rows_px = np.asarray(rows_px) - used.min()
    return StackedScan(
        depth_mm=canvas.depth.astype(float),
        colour=canvas.mean_colour(),
        coverage=canvas.count.astype(np.int32),
        marker_mask=canvas.markers > 0,
        rows_px=rows_px,
        refinement_px=np.asarray(refinement_px),
        px_per_mm_u=grid.px_per_mm_u,
        px_per_mm_v=grid.px_per_mm_v,
    )


class _Canvas:
    """The stacked surface as it grows: deepest depth, colour sums, counts, markers."""

    def __init__(self, rows: int, cols: int, colour: bool):
        self.depth = np.zeros((rows, cols), np.float32)
        self.relief = np.zeros((rows, cols), np.float32)
        self.count = np.zeros((rows, cols), np.float32)
        self.markers = np.zeros((rows, cols), np.uint8)
        self.colour_sum = np.zeros((rows, cols, 3), np.float32) if colour else None

    def best_nudge(self, band: np.ndarray, row: float, reach: int) -> float:
        """The rows (within +-`reach`, to a fraction: the peak of a parabola through the
        best whole row and its neighbours) that best match the relief `band` placed at `row`
        to the canvas's relief so far, by normalised cross-correlation; 0 when either has
        no texture."""
        if float(np.ptp(band)) < MIN_TEXTURE_MM:
            return 0
        scores = {}
        for nudge in range(-reach, reach + 1):
            placed, weight, start = self._placed(band, row + nudge)
            seen = self.count[start : start + len(placed)] > 0
            both = (weight > 0.99) & seen
            if both.sum() < MIN_OVERLAP_PX:
                continue
            old = self.relief[start : start + len(placed)][both]
            new = placed[both]
            if float(np.ptp(old)) < MIN_TEXTURE_MM:
                continue
            scores[nudge] = _ncc(old, new)
        if not scores:
            return 0
        best = max(scores, key=scores.get)
        if best - 1 not in scores or best + 1 not in scores:
            return float(best)
        below, peak, above = scores[best - 1], scores[best], scores[best + 1]
        curvature = below - 2 * peak + above
        fraction = 0.5 * (below - above) / curvature if curvature < 0 else 0.0
        return best + float(np.clip(fraction, -0.5, 0.5))

    def add(self, sample: ScanSample, band, relief, first: int, last: int, row: float) -> None:
        placed, weight, start = self._placed(band, row)
        stop = start + len(placed)
        inside = weight > 0.99
        for target, values in ((self.depth, placed), (self.relief, self._placed(relief, row)[0])):
            part = target[start:stop]
            part[inside] = np.maximum(part[inside], values[inside])
        self.count[start:stop] += inside
        if self.colour_sum is not None and sample.unwarped is not None:
            colour, _, _ = self._placed(sample.image_rows(first, last).astype(np.float32), row)
            self.colour_sum[start:stop][inside] += colour[inside]
        if sample.markers_px is not None and len(sample.markers_px):
            xy = np.asarray(sample.markers_px, float)
            keep = (xy[:, 1] >= first) & (xy[:, 1] < last)
            for col, frame_row in xy[keep]:
                centre = (round(col * 4), round((frame_row - first + row) * 4))
                cv2.circle(self.markers, centre, round(MARKER_RADIUS_PX * 4), 1, -1, shift=2)

    def _placed(self, image: np.ndarray, row: float) -> tuple[np.ndarray, np.ndarray, int]:
        """`image` shifted down by the fraction of `row` (bilinear), its weight (1 where
        wholly inside the image), and the canvas row it starts at."""
        start = math.floor(row)
        fraction = row - start
        rows, cols = image.shape[:2]
        shift = np.float32([[1, 0, 0], [0, 1, fraction]])
        placed = cv2.warpAffine(image, shift, (cols, rows + 1), flags=cv2.INTER_LINEAR)
        ones = np.ones((rows, cols), np.float32)
        weight = cv2.warpAffine(ones, shift, (cols, rows + 1), flags=cv2.INTER_LINEAR)
        stop = min(start + rows + 1, len(self.depth))
        return placed[: stop - start], weight[: stop - start], start

    def crop(self, start: int, stop: int) -> None:
        """Keep canvas rows [start, stop): the ones some frame saw."""
        for name in ("depth", "relief", "count", "markers", "colour_sum"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, value[start:stop])

    def mean_colour(self) -> np.ndarray | None:
        if self.colour_sum is None:
            return None
        mean = self.colour_sum / np.maximum(self.count, 1)[..., None]
        return np.clip(mean + 0.5, 0, 255).astype(np.uint8)


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    scale = float(np.sqrt((a * a).sum() * (b * b).sum()))
    return float((a * b).sum() / scale) if scale > 0 else 0.0
