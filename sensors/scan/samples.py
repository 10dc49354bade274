"""One tactile frame of a scan and where the roller was when it was taken.

A scan uses only each frame's band round the contact line, so a sample keeps only rows of
the patch round it (a frame's depth and picture whole are 1.2 MB: a cup scanned all round,
some 12,000 frames, would not fit in memory).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BAND_HALF_WIDTH_MM = 3.0  # of the patch round the contact line (v = 0) each frame adds
KEPT_HALF_WIDTH_MM = 4.0  # what a sample keeps of its frame round that line


@dataclass(frozen=True)
class ScanSample:
    """Rows of a frame's depth map (mm, into the gel) and of its unwarped image, its
    current marker centres (px in the whole patch; None if not kept), with the roller's
    angle and pivot at its capture.

    `depth_mm` and `unwarped` hold the patch's rows from `first_row` on (all of them by
    default) of a patch `patch_shape` (rows, cols) in size; `pass_index` numbers the scan's
    passes (the cup's traverses); a card has one.
    """

    capture_time_s: float
    roller_angle_rad: float
    pivot_rad: float
    depth_mm: np.ndarray
    unwarped: np.ndarray | None = None
    markers_px: np.ndarray | None = None
    pass_index: int = 0
    grip_width_m: float | None = None  # between the rollers' surfaces, if read
    first_row: int = 0
    patch_rows: int | None = None  # None: depth_mm holds every row

    @property
    def patch_shape(self) -> tuple[int, int]:
        rows = self.patch_rows if self.patch_rows is not None else self.depth_mm.shape[0]
        return int(rows), int(self.depth_mm.shape[1])

    def depth_rows(self, first: int, last: int) -> np.ndarray:
        """Depth of the patch's rows [first, last).

        Raises:
            ValueError: rows the sample did not keep.
        """
        return self.depth_mm[self._kept(first, last)]

    def image_rows(self, first: int, last: int) -> np.ndarray:
        """The unwarped image's rows [first, last) (ValueError: rows not kept, or no image)."""
        if self.unwarped is None:
            raise ValueError("this sample kept no image")
        return self.unwarped[self._kept(first, last)]

    def _kept(self, first: int, last: int) -> slice:
        stop = self.first_row + self.depth_mm.shape[0]
        if not self.first_row <= first <= last <= stop:
            raise ValueError(
                f"rows {first}-{last} of the patch asked for; the sample kept"
                f" {self.first_row}-{stop}"
            )
        return slice(first - self.first_row, last - self.first_row)

    @classmethod
    def of_frame(
        cls,
        frame,
        roller_angle_rad: float,
        pivot_rad: float,
        pass_index: int = 0,
        grip_width_m: float | None = None,
        rows: tuple[int, int] | None = None,
    ):
        """From a `TactileFrame` (its markers where the tracker found them now), keeping
        the patch's `rows` [first, last) of its depth (float32) and image (default: all)."""
        if frame.depth_mm is None:
            raise ValueError(
                f"tactile frame {frame.sequence} of finger {frame.finger} has no depth"
            )
        markers = None
        if frame.marker_positions_px is not None and frame.marker_displacements_px is not None:
            markers = np.asarray(frame.marker_positions_px) + np.asarray(
                frame.marker_displacements_px
            )
        depth = np.asarray(frame.depth_mm)
        first, last = rows if rows is not None else (0, depth.shape[0])
        image = frame.unwarped_image
        return cls(
            capture_time_s=frame.capture_time_s,
            roller_angle_rad=float(roller_angle_rad),
            pivot_rad=float(pivot_rad),
            depth_mm=np.array(depth[first:last], np.float32),
            unwarped=None if image is None else np.array(image[first:last]),
            markers_px=markers,
            pass_index=pass_index,
            grip_width_m=grip_width_m,
            first_row=first,
            patch_rows=depth.shape[0],
        )


def angle_at(times_s: np.ndarray, angles_rad: np.ndarray, capture_time_s: float) -> float:
    """The roller's angle at a frame's capture time, interpolated in its angle readings
    (the frame arrives a camera latency after it was taken)."""
    times_s, angles_rad = np.asarray(times_s, float), np.asarray(angles_rad, float)
    if times_s.size == 0:
        raise ValueError("no roller angle readings to place the frame with")
    return float(np.interp(capture_time_s, times_s, angles_rad))
