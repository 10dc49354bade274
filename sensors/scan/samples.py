"""One tactile frame of a scan and where the roller was when it was taken."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ScanSample:
    """A frame's depth map (mm, into the gel), its unwarped image and current marker
    centres (px; None if not kept), with the roller's angle and pivot at its capture.

    `pass_index` numbers the scan's passes (the cup's traverses); a card has one.
    """

    capture_time_s: float
    roller_angle_rad: float
    pivot_rad: float
    depth_mm: np.ndarray
    unwarped: np.ndarray | None = None
    markers_px: np.ndarray | None = None
    pass_index: int = 0
    grip_width_m: float | None = None  # between the rollers' surfaces, if read

    @classmethod
    def of_frame(
        cls,
        frame,
        roller_angle_rad: float,
        pivot_rad: float,
        pass_index: int = 0,
        grip_width_m: float | None = None,
    ):
        """From a `TactileFrame` (its markers where the tracker found them now)."""
        if frame.depth_mm is None:
            raise ValueError(
                f"tactile frame {frame.sequence} of finger {frame.finger} has no depth"
            )
        markers = None
        if frame.marker_positions_px is not None and frame.marker_displacements_px is not None:
            markers = np.asarray(frame.marker_positions_px) + np.asarray(
                frame.marker_displacements_px
            )
        return cls(
            capture_time_s=frame.capture_time_s,
            roller_angle_rad=float(roller_angle_rad),
            pivot_rad=float(pivot_rad),
            depth_mm=np.asarray(frame.depth_mm, float),
            unwarped=frame.unwarped_image,
            markers_px=markers,
            pass_index=pass_index,
            grip_width_m=grip_width_m,
        )


def angle_at(times_s: np.ndarray, angles_rad: np.ndarray, capture_time_s: float) -> float:
    """The roller's angle at a frame's capture time, interpolated in its angle readings
    (the frame arrives a camera latency after it was taken)."""
    times_s, angles_rad = np.asarray(times_s, float), np.asarray(angles_rad, float)
    if times_s.size == 0:
        raise ValueError("no roller angle readings to place the frame with")
    return float(np.interp(capture_time_s, times_s, angles_rad))
