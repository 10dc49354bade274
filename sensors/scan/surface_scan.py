"""A round surface scanned in passes (the paper's cup, Fig. 5D-F): every touched pixel laid
along the roller's normal, placed on the unrolled surface by the roller's travel (a tilted
pivot screws the object round a little each pass), the passes aligned by cross-correlation,
then wrapped onto the cylinder the grip's width measures.

The scan's frame: z up the object's axis (the roller's travel at pivot 0 and positive
speed moves the object's surface up), origin on that axis at the first contact's height;
x towards the scanning roller's first contact; y so that the roller's axis (the unwarped
image's columns, left to right) points along +y there.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from trrg_bt.sensors.scan.pass_alignment import best_shift_px, rasterise
from trrg_bt.sensors.scan.patch_grid import PatchGrid
from trrg_bt.sensors.scan.ply import write_ply
from trrg_bt.sensors.scan.recording import ScanRecording, ScanResult
from trrg_bt.sensors.scan.rendering import render_cloud, write_png
from trrg_bt.sensors.scan.samples import BAND_HALF_WIDTH_MM
from trrg_bt.sensors.scan.sharpening import legible_relief
from trrg_bt.sensors.scan.surface_points import lift_along_normal

UNROLLED_PX_PER_MM = 8.0
# Across the passes (round the object) the screw's turn is uncertain (the turntable's
# drag, the pivots' zero); along them the roller's angle is good, and a plain wall would
# match itself almost anywhere along it.
PASS_SEARCH_MM = (2.0, 0.5)
MARGIN_MM = 3.0
LOGO_STROKE_MM = 2.0  # the unrolled picture shows relief up to this wide
# Which way a positive pivot screws the object round, in the unrolled picture: the
# roller's axis turned by the pivot from +y towards +z.
TILT_SENSE = 1.0


def finish_surface(recording: ScanRecording, directory: Path, name: str) -> ScanResult:
    """Points of every pass, aligned; write `<name>.ply`, `<name>.png` (the unrolled
    relief) and `<name>_cloud.png` (the points, seen from the scanning roller)."""
    samples = recording.samples
    across_mm, along_mm, relief_mm, pass_of = unrolled_points(recording, name)
    shifts = align_passes(across_mm, along_mm, relief_mm, pass_of)
    for index, (d_across, d_along) in shifts.items():
        mine = pass_of == index
        across_mm[mine] += d_across
        along_mm[mine] += d_along
    origin, shape = _extent(across_mm, along_mm)
    # one point per pixel of the unrolled surface: the frames overlap many times over
    unrolled = rasterise(across_mm, along_mm, relief_mm, origin, shape, UNROLLED_PX_PER_MM, -np.inf)
    rows, cols = np.nonzero(np.isfinite(unrolled))
    relief_mm = unrolled[rows, cols].astype(float)
    across_mm = origin[0] + cols / UNROLLED_PX_PER_MM
    along_mm = origin[1] + rows / UNROLLED_PX_PER_MM
    unrolled = np.flipud(np.where(np.isfinite(unrolled), unrolled, 0.0))  # up the object at the top
    widths = [s.grip_width_m for s in samples if s.grip_width_m is not None]
    radius_m = float(np.median(widths)) / 2 if widths else None
    points_m = wrap(across_mm, along_mm, relief_mm, radius_m)
    grey = np.clip(relief_mm / max(float(np.percentile(relief_mm, 99.5)), 1e-6) * 255, 0, 255)
    colours = np.repeat(grey.astype(np.uint8)[:, None], 3, axis=1)
    image = legible_relief(unrolled, UNROLLED_PX_PER_MM, background_mm=LOGO_STROKE_MM)
    files = {
        "relief": write_png(directory / f"{name}.png", image),
        "cloud": write_ply(directory / f"{name}.ply", points_m, colours),
        "cloud_render": write_png(
            directory / f"{name}_cloud.png", render_cloud(points_m, view_axis=0)
        ),
    }
    covered_mm2 = len(points_m) / UNROLLED_PX_PER_MM**2
    summary = (
        f"{len(samples)} frames of finger {recording.finger} in {len(set(pass_of.tolist()))}"
        f" passes, {len(points_m)} points over {covered_mm2:.0f} mm^2"
        + (f" of a {1000 * radius_m:.1f} mm radius" if radius_m else "")
    )
    return ScanResult(
        name=name,
        kind="surface",
        finger=recording.finger,
        image=image,
        depth_mm=unrolled,
        px_per_mm=(UNROLLED_PX_PER_MM, UNROLLED_PX_PER_MM),
        points_m=points_m,
        colours=colours,
        files=files,
        frames=len(samples),
        summary=summary,
        radius_m=radius_m,
        pass_shifts_mm=shifts,
    )


def unrolled_points(recording: ScanRecording, name: str = "scan"):
    """Every touched pixel of every frame on the unrolled surface, before the passes are
    aligned: across (mm, round the object), along (mm, up it), relief (mm, proud of the
    bare surface under the contact) and the pass it belongs to.

    Raises:
        ValueError: no frame touched anything.
    """
    samples = recording.samples
    grid = PatchGrid(*samples[0].patch_shape, recording.geometry)
    first, last = grid.band_rows(BAND_HALF_WIDTH_MM)
    radius_mm = 1000 * grid.geometry.mid_radius_m
    across, along, relief, passes = [], [], [], []
    contact = np.zeros(2)  # the contact line's place on the unrolled surface (mm)
    for k, sample in enumerate(samples):
        if k:
            turned = sample.roller_angle_rad - samples[k - 1].roller_angle_rad
            travel = _travel_direction(sample.pivot_rad)
            # the surface moves with the roller's: the contact runs the other way over it
            contact -= radius_mm * turned * travel
        points, _, _, depth = lift_along_normal(sample.depth_rows(first, last), grid, first)
        if not len(points):
            continue
        points_mm = points * 1000.0
        # the object's surface under the bare contact: its press is the frame's median
        wall_mm = radius_mm - float(np.median(depth))
        height_mm = wall_mm - points_mm[:, 0]
        c, s = math.cos(sample.pivot_rad), TILT_SENSE * math.sin(sample.pivot_rad)
        a, b = points_mm[:, 2], points_mm[:, 1]  # along the roller's axis, its travel
        across.append(contact[0] + c * a - s * b)
        along.append(contact[1] + s * a + c * b)
        relief.append(np.maximum(height_mm, 0.0))
        passes.append(np.full(len(points), sample.pass_index))
    if not across:
        raise ValueError(f"scan '{name}': none of its {len(samples)} frames touched anything")
    return (
        np.concatenate(across),
        np.concatenate(along),
        np.concatenate(relief),
        np.concatenate(passes),
    )


def _travel_direction(pivot_rad: float) -> np.ndarray:
    """Where a positive roller speed moves the surface, on the unrolled picture (across,
    along): the roller's travel direction turned by the pivot."""
    return np.array([-TILT_SENSE * math.sin(pivot_rad), math.cos(pivot_rad)])


def align_passes(across_mm, along_mm, relief_mm, pass_of) -> dict[int, tuple[float, float]]:
    """Each pass's shift (mm, across and along) that best fits it to the passes before
    it, by cross-correlation of their relief on the unrolled surface."""
    origin, shape = _extent(across_mm, along_mm, margin_mm=MARGIN_MM + max(PASS_SEARCH_MM))
    search_px = tuple(round(mm * UNROLLED_PX_PER_MM) for mm in PASS_SEARCH_MM)
    order = sorted(set(pass_of.tolist()))
    first = pass_of == order[0]
    mosaic = rasterise(
        across_mm[first], along_mm[first], relief_mm[first], origin, shape, UNROLLED_PX_PER_MM
    )
    shifts: dict[int, tuple[float, float]] = {}
    for index in order[1:]:
        mine = pass_of == index
        image = rasterise(
            across_mm[mine], along_mm[mine], relief_mm[mine], origin, shape, UNROLLED_PX_PER_MM
        )
        d_cols, d_rows = best_shift_px(mosaic, image, search_px)
        shift = (d_cols / UNROLLED_PX_PER_MM, d_rows / UNROLLED_PX_PER_MM)
        shifts[index] = shift
        moved = rasterise(
            across_mm[mine] + shift[0],
            along_mm[mine] + shift[1],
            relief_mm[mine],
            origin,
            shape,
            UNROLLED_PX_PER_MM,
        )
        mosaic = np.maximum(mosaic, moved)
    return shifts


def wrap(across_mm, along_mm, relief_mm, radius_m: float | None) -> np.ndarray:
    """Unrolled points on the cylinder of `radius_m` (None: left flat, relief as x)."""
    if radius_m is None:
        return np.stack([relief_mm, across_mm, along_mm], axis=1) / 1000.0
    radius_mm = 1000 * radius_m
    angle = across_mm / radius_mm
    r = radius_mm + relief_mm
    return np.stack([r * np.cos(angle), r * np.sin(angle), along_mm], axis=1) / 1000.0


def _extent(across_mm, along_mm, margin_mm: float = MARGIN_MM):
    """Origin (mm) and shape (rows, cols) of an unrolled picture holding every point."""
    lo = (float(across_mm.min()) - margin_mm, float(along_mm.min()) - margin_mm)
    cols = math.ceil((float(across_mm.max()) + margin_mm - lo[0]) * UNROLLED_PX_PER_MM) + 1
    rows = math.ceil((float(along_mm.max()) + margin_mm - lo[1]) * UNROLLED_PX_PER_MM) + 1
    return lo, (rows, cols)
