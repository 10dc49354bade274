"""The `surface_scan` controller: behaviours hand it a finger's tactile frames as a roller
travels over a surface, with the roller's angle readings, and ask it for the scan at the
end; it stacks, fills, sharpens or reconstructs, and writes the files.

Loaded with the run's controllers on every run: the image work (OpenCV) is imported only
when a scan is finished.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.sensors.scan.patch_grid import PatchGrid
from trrg_bt.sensors.scan.samples import KEPT_HALF_WIDTH_MM, ScanSample, angle_at

SURFACE_SCAN = "surface_scan"  # the controller's name
KINDS = ("strip", "surface")  # a flat face rolled past (card); a round one in passes (cup)
MIN_FRAMES = 2


@dataclass
class ScanRecording:
    """One finger's frames of a scan in progress, with the roller readings to place them."""

    finger: str
    geometry: RollerGeometry
    samples: list[ScanSample] = field(default_factory=list)
    reading_times_s: list[float] = field(default_factory=list)
    roller_angles_rad: list[float] = field(default_factory=list)
    pivots_rad: list[float] = field(default_factory=list)
    grip_widths_m: list[float] = field(default_factory=list)
    pass_index: int = 0
    last_sequence: int = -1

    def read_roller(
        self,
        time_s: float,
        roller_angle_rad: float,
        pivot_rad: float,
        grip_width_m: float = math.nan,
    ) -> None:
        """The finger's measured roller angle and pivot at run time `time_s`, and the width
        between both rollers (the base joints' readings summed; NaN: not read)."""
        self.reading_times_s.append(float(time_s))
        self.roller_angles_rad.append(float(roller_angle_rad))
        self.pivots_rad.append(float(pivot_rad))
        self.grip_widths_m.append(float(grip_width_m))

    def add(self, frame) -> bool:
        """Keep `frame` (a TactileFrame of this finger: the rows of its patch round the
        contact line) unless it was kept already or carries no depth; the roller's angle at
        its capture is interpolated in the readings. True if kept."""
        if frame.sequence == self.last_sequence or frame.depth_mm is None:
            return False
        if frame.finger != self.finger:
            raise ValueError(f"a scan of finger {self.finger} was given a frame of {frame.finger}")
        self.last_sequence = frame.sequence
        times = self.reading_times_s
        angle = angle_at(times, self.roller_angles_rad, frame.capture_time_s)
        pivot = angle_at(times, self.pivots_rad, frame.capture_time_s)
        width = angle_at(times, self.grip_widths_m, frame.capture_time_s)
        rows = PatchGrid.of(frame.depth_mm, self.geometry).band_rows(KEPT_HALF_WIDTH_MM)
        sample = ScanSample.of_frame(
            frame, angle, pivot, self.pass_index, None if math.isnan(width) else width, rows
        )
        self.samples.append(sample)
        return True

    def next_pass(self) -> None:
        """Frames from now on belong to the scan's next pass."""
        self.pass_index += 1


@dataclass(frozen=True)
class ScanResult:
    """A finished scan: its picture, its depth, its points and the files written.

    `image` is the legible picture (uint8 grey: a strip's sharpened relief; a surface's
    unrolled depth), rows along the roller's travel with the way a positive roller speed
    moves the surface at the top, columns along the roller (its -z end left);
    `points_m` (N x 3) the surface's points in the scan's frame (see `kind`'s docs).
    """

    name: str
    kind: str
    finger: str
    image: np.ndarray
    depth_mm: np.ndarray
    px_per_mm: tuple[float, float]  # along the image's columns, rows
    points_m: np.ndarray
    colours: np.ndarray | None
    files: dict[str, Path]
    frames: int
    summary: str
    radius_m: float | None = None  # a surface scan's cylinder (None: a strip, or unknown)
    pass_shifts_mm: dict[int, tuple[float, float]] = field(default_factory=dict)


class SurfaceScanner:
    """Makes recordings and finishes them (the `surface_scan` controller)."""

    def __init__(self, geometry: RollerGeometry | None = None):
        self.geometry = geometry or RollerGeometry()

    def new_recording(self, finger: str) -> ScanRecording:
        return ScanRecording(finger, self.geometry)

    def finish(
        self, recording: ScanRecording, kind: str, output_dir: str | Path, name: str
    ) -> ScanResult:
        """Make the scan of `recording` and write its files to `output_dir`
        (`<name>.png`, `<name>.ply` and the intermediate pictures).

        Raises:
            ValueError: an unknown kind, or too few frames to make a scan of.
            OSError: the files cannot be written.
        """
        if kind not in KINDS:
            raise ValueError(f"scan kind '{kind}': use one of {', '.join(KINDS)}")
        if len(recording.samples) < MIN_FRAMES:
            raise ValueError(
                f"scan '{name}' has {len(recording.samples)} tactile frames of finger"
                f" {recording.finger}; it needs at least {MIN_FRAMES}"
            )
        directory = Path(output_dir)
        directory.mkdir(parents=True, exist_ok=True)
        if kind == "strip":
            from trrg_bt.sensors.scan.strip_scan import finish_strip

            return finish_strip(recording, directory, name)
        from trrg_bt.sensors.scan.surface_scan import finish_surface

        return finish_surface(recording, directory, name)


SURFACE_SCANNER = SurfaceScanner()
