"""A flat face rolled past the roller (the paper's credit card, Fig. 5A-C): the frames
stacked, the markers filled in the stacked colour image, the relief sharpened; the face's
points as a height field."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trrg_bt.sensors.scan.marker_fill import fill_markers
from trrg_bt.sensors.scan.ply import write_ply
from trrg_bt.sensors.scan.recording import ScanRecording, ScanResult
from trrg_bt.sensors.scan.rendering import render_cloud, write_png
from trrg_bt.sensors.scan.sharpening import legible_relief
from trrg_bt.sensors.scan.stacking import StackedScan, stack_strip

MIN_POINT_DEPTH_MM = 0.02  # depth pixels shallower than this are not touched: no point


def finish_strip(recording: ScanRecording, directory: Path, name: str) -> ScanResult:
    """Stack, fill, sharpen; write `<name>.png` (the relief), `<name>_stacked.png` (the
    frames' colour, markers and all), `<name>_filled.png` (markers filled),
    `<name>.ply` and `<name>_cloud.png`."""
    stacked = stack_strip(recording.samples, recording.geometry)
    # the canvas has -v (where a positive roller speed moves the surface) downwards
    image = np.flipud(legible_relief(stacked.depth_mm, stacked.px_per_mm_v))
    depth = np.flipud(stacked.depth_mm)
    files = {"relief": write_png(directory / f"{name}.png", image)}
    if stacked.colour is not None:
        filled = fill_markers(stacked.colour, stacked.marker_mask)
        files["stacked"] = write_png(directory / f"{name}_stacked.png", np.flipud(stacked.colour))
        files["filled"] = write_png(directory / f"{name}_filled.png", np.flipud(filled))
    points, colours = height_field_points(depth, stacked)
    files["cloud"] = write_ply(directory / f"{name}.ply", points, colours)
    files["cloud_render"] = write_png(
        directory / f"{name}_cloud.png", render_cloud(points, view_axis=2)
    )
    touched = int(np.count_nonzero(depth > MIN_POINT_DEPTH_MM))
    summary = (
        f"{len(recording.samples)} frames of finger {recording.finger} stacked over"
        f" {depth.shape[0] / stacked.px_per_mm_v:.1f} mm of travel; {touched} pixels touched;"
        f" cross-correlation moved {np.count_nonzero(stacked.refinement_px)} frames"
    )
    return ScanResult(
        name=name,
        kind="strip",
        finger=recording.finger,
        image=image,
        depth_mm=depth,
        px_per_mm=(stacked.px_per_mm_u, stacked.px_per_mm_v),
        points_m=points,
        colours=colours,
        files=files,
        frames=len(recording.samples),
        summary=summary,
    )


def height_field_points(depth_mm: np.ndarray, stacked: StackedScan):
    """The touched pixels as points (m): x along the roller, y along the travel (up the
    picture), z the depth felt; grey by depth."""
    rows, cols = np.nonzero(depth_mm > MIN_POINT_DEPTH_MM)
    depth = depth_mm[rows, cols]
    points = (
        np.stack(
            [
                cols / stacked.px_per_mm_u,
                (depth_mm.shape[0] - rows) / stacked.px_per_mm_v,
                depth,
            ],
            axis=1,
        )
        / 1000.0
    )
    grey = np.clip(depth / max(float(depth.max(initial=0.0)), 1e-9) * 255, 0, 255).astype(np.uint8)
    return points, np.repeat(grey[:, None], 3, axis=1)
