"""Marker detection on other gels: the geometry measured at calibration (`markers.
measure_geometry`) against the fixed defaults (this hand's 0.7 mm markers at 8 px/mm).

The simulator's renderer draws gels with other markers (diameter, pitch along and around the
roller, ink albedo: the coating's is 0.8) and the 640 x 480 camera or a 320 x 240 one
(unwarped at 8 or 4 px/mm), through the optics' true unwarp maps; the true marker centres
come from the print's layout. Per gel: the geometry measured in two no-contact frames;
then in a no-contact frame, a press (0.3 mm deep, sigma 3 mm, mid-patch) and the press with
a drag (0.5 mm along the roller, sigma 6 mm), the markers found (recall of the markers a
diameter inside the gel region, precision against all of them) with the defaults and with
the measured geometry; the tracker (`markers.track`, T = 0.3 pitch, the pipeline's) from
the no-contact frame to the pressed and dragged one: markers matched, and the median error
of the drag read in the markers where it is over half its peak. Detection time: p50 wall
and CPU per call, no-contact frames. One core (pinned to CPU 0). Reports; exits 0 whatever
the numbers (1 on an error). About a minute.

    .venv/bin/python bench/marker_geometry.py
"""

from __future__ import annotations

import single_core  # one thread per library: before numpy is imported

# isort: split

import dataclasses  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from perception_shared import machine_facts  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from trrg_bt.drivers.sim.tactile.camera import GRID_SHAPE  # noqa: E402
from trrg_bt.drivers.sim.tactile.gel_image import GelAppearance, GelRenderer  # noqa: E402
from trrg_bt.drivers.sim.tactile.optics import LensModel, TactileOptics  # noqa: E402
from trrg_bt.sensors.markers import detect, measure_geometry, track  # noqa: E402
from trrg_bt.sensors.pipeline import TRACK_THRESHOLD_PER_PITCH  # noqa: E402
from trrg_bt.sensors.roller_print import gel_region  # noqa: E402

cv2.setNumThreads(1)

ANGLE_RAD = 0.1
PRESS_M, PRESS_SIGMA_M = 0.0003, 0.003
SHEAR_M, SHEAR_SIGMA_M = 0.0005, 0.006
TIMED_CALLS = 100


@dataclass(frozen=True)
class Gel:
    diameter_mm: float = 0.7
    columns: int = 64  # markers around the roller
    pitch_u_mm: float = 2.0  # along it
    ink: float = 0.07
    small_camera: bool = False
    px_per_mm: float = 8.0


GELS = {
    "this hand's: 0.7 mm, 64 x 2 mm": Gel(),
    "0.4 mm dots": Gel(diameter_mm=0.4),
    "1.0 mm dots, 48 x 2.5 mm": Gel(diameter_mm=1.0, columns=48, pitch_u_mm=2.5),
    "1.6 mm dots, 32 x 4 mm": Gel(diameter_mm=1.6, columns=32, pitch_u_mm=4.0),
    "0.5 mm dots, 96 x 1.4 mm": Gel(diameter_mm=0.5, columns=96, pitch_u_mm=1.4),
    "ink 0.45 (0.44 dark)": Gel(ink=0.45),
    "ink 0.6 (0.25 dark)": Gel(ink=0.6),
    "320 x 240 at 4 px/mm": Gel(small_camera=True, px_per_mm=4.0),
    "320 x 240, 1.0 mm, 48 x 2.5 mm": Gel(
        diameter_mm=1.0, columns=48, pitch_u_mm=2.5, small_camera=True, px_per_mm=4.0
    ),
    "320 x 240, ink 0.45": Gel(ink=0.45, small_camera=True, px_per_mm=4.0),
}


class Sensor:
    """Unwarped frames of one gel, and where its markers truly are."""

    def __init__(self, gel: Gel):
        lens = LensModel()
        if gel.small_camera:  # the same lens at half the resolution
            lens = dataclasses.replace(
                lens, width_px=320, height_px=240, fx_px=170.0, fy_px=170.0, cx_px=161.2,
                cy_px=118.45,
            )  # fmt: skip
        optics = TactileOptics(lens=lens)
        appearance = GelAppearance(
            marker_diameter_m=gel.diameter_mm / 1000,
            marker_columns=gel.columns,
            marker_pitch_u_m=gel.pitch_u_mm / 1000,
            marker_rows=int(27.0 / gel.pitch_u_mm),
            ink_albedo=gel.ink,
        )
        self.gel, self.optics = gel, optics
        self.renderer = GelRenderer(optics, appearance)
        self.map_x, self.map_y = optics.unwarp_maps(gel.px_per_mm)
        self.region = gel_region(self.map_x >= 0, gel.px_per_mm)
        u, v = optics.patch_grid(*GRID_SHAPE)
        grid_u, grid_v = np.meshgrid(u, v, indexing="ij")
        self._du_m = optics.roller.r0_m * (grid_u - np.mean(optics.u_range_rad))
        self._dv_m = np.asarray(optics.roller.radius_at(grid_u)) * grid_v

    def frame(self, seed: int, contact: str = "none") -> np.ndarray:
        r2 = self._du_m**2 + self._dv_m**2
        depth = shear = None
        if contact != "none":
            depth = PRESS_M * np.exp(-r2 / (2 * PRESS_SIGMA_M**2))
        if "drag" in contact:
            shear = np.zeros((*GRID_SHAPE, 2))
            shear[..., 0] = SHEAR_M * np.exp(-r2 / (2 * SHEAR_SIGMA_M**2))
        raw = self.renderer.render(depth, shear, ANGLE_RAD, np.random.default_rng(seed))
        return cv2.remap(raw, self.map_x, self.map_y, cv2.INTER_LINEAR)

    def centres(self, interior: bool) -> np.ndarray:
        o, a = self.optics, self.renderer.appearance
        rows_px, cols_px = self.map_x.shape
        u0, u1 = o.u_range_rad
        s_u = a.marker_first_row_m + a.marker_pitch_u_m * np.arange(a.marker_rows)
        u = u0 + s_u / o.roller.r0_m
        v_rotor = (np.arange(a.marker_columns) + 0.5) * 2 * math.pi / a.marker_columns
        v = np.mod(v_rotor + ANGLE_RAD + math.pi, 2 * math.pi) - math.pi
        cc, rr = np.meshgrid(
            (u - u0) / (u1 - u0) * cols_px - 0.5,
            (o.patch_half_angle_rad - v) / (2 * o.patch_half_angle_rad) * rows_px - 0.5,
        )
        xy = np.column_stack([cc.ravel(), rr.ravel()])
        margin = round(self.gel.diameter_mm * self.gel.px_per_mm) + 1 if interior else 0
        keep = cv2.erode(self.region.astype(np.uint8), np.ones((2 * margin + 1,) * 2, np.uint8))
        r, c = np.rint(xy[:, 1]).astype(int), np.rint(xy[:, 0]).astype(int)
        inside = (r >= 0) & (r < rows_px) & (c >= 0) & (c < cols_px)
        xy, r, c = xy[inside], r[inside], c[inside]
        return xy if not interior else xy[keep[r, c] > 0]

    def drag_px(self, xy: np.ndarray) -> np.ndarray:
        o = self.optics
        rows_px, cols_px = self.map_x.shape
        u0, u1 = o.u_range_rad
        u = u0 + (xy[:, 0] + 0.5) / cols_px * (u1 - u0)
        v = o.patch_half_angle_rad * (1 - 2 * (xy[:, 1] + 0.5) / rows_px)
        du = o.roller.r0_m * (u - np.mean(o.u_range_rad))
        dv = np.asarray(o.roller.radius_at(u)) * v
        return (
            SHEAR_M * np.exp(-(du**2 + dv**2) / (2 * SHEAR_SIGMA_M**2)) * 1e3 * self.gel.px_per_mm
        )


def found(sensor: Sensor, image: np.ndarray, contact: str, pitch_px: float, **settings):
    """(recall, precision) of one detection."""
    xy = detect(image, mask=sensor.region, **settings)
    interior, every = sensor.centres(True), sensor.centres(False)
    if "drag" in contact:
        interior = interior + np.column_stack([sensor.drag_px(interior), 0 * interior[:, 0]])
        every = every + np.column_stack([sensor.drag_px(every), 0 * every[:, 0]])
    if len(xy) == 0:
        return 0.0, 0.0
    gate = 0.25 * pitch_px
    hit = cKDTree(every).query(xy)[0] < gate
    distance, nearest = cKDTree(interior).query(xy)
    return len(np.unique(nearest[distance < gate])) / len(interior), float(hit.mean())


def main() -> int:
    pinned = single_core.pin_to_one_core()
    start = time.perf_counter()
    print("Marker detection on other gels: measured geometry vs the fixed defaults")
    for line in machine_facts(pinned):
        print(line)
    print(
        "  found: recall of the markers inside the gel region / precision, defaults -> measured;"
        " track: no contact -> press + drag, T = 0.3 pitch\n"
    )
    header = (
        f"  {'gel':32} {'measured d/pitch px, dark':>26}  {'no contact':>21}  {'press':>21}"
        f"  {'press + drag':>21}  {'matched':>7} {'drag err':>8}"
    )
    print(header)
    for name, gel in GELS.items():
        sensor = Sensor(gel)
        geometry = measure_geometry([sensor.frame(1), sensor.frame(2)], mask=sensor.region)
        cells = []
        for seed, contact in ((3, "none"), (4, "press"), (5, "press + drag")):
            image = sensor.frame(seed, contact)
            r0, p0 = found(sensor, image, contact, geometry.pitch_px)
            r1, p1 = found(sensor, image, contact, geometry.pitch_px, geometry=geometry)
            cells.append(f"{r0:4.2f}/{p0:4.2f} -> {r1:4.2f}/{p1:4.2f}")
        reference = detect(sensor.frame(6), mask=sensor.region, geometry=geometry)
        current = detect(sensor.frame(7, "press + drag"), mask=sensor.region, geometry=geometry)
        result = track(
            reference, current, threshold_px=TRACK_THRESHOLD_PER_PITCH * geometry.pitch_px
        )
        drag = sensor.drag_px(reference)
        core = (drag > 0.5 * SHEAR_M * 1e3 * gel.px_per_mm) & result.matched
        error = float(np.median(result.displacement_px[core, 0] - drag[core]))
        measured = (
            f"{geometry.diameter_px:5.2f} ({gel.diameter_mm * gel.px_per_mm:4.1f})"
            f" / {geometry.pitch_px:5.2f}, {geometry.darkness:4.2f}"
        )
        print(
            f"  {name:32} {measured:>26}  {'  '.join(cells)}  {result.matched.mean():7.1%}"
            f" {error:+7.2f}px"
        )

    sensor = Sensor(GELS["this hand's: 0.7 mm, 64 x 2 mm"])
    frames = [sensor.frame(10 + k) for k in range(10)]
    geometry = measure_geometry(frames[:2], mask=sensor.region)
    wall, cpu = [], []
    for k in range(TIMED_CALLS):
        t0, c0 = time.perf_counter(), time.process_time()
        detect(frames[k % len(frames)], mask=sensor.region, geometry=geometry)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    h, w = frames[0].shape[:2]
    print(
        f"\n  detect(), {w} x {h} unwarped frame, this hand's gel: p50 {np.median(wall) * 1e3:.2f}"
        f" ms wall, {np.median(cpu) * 1e3:.2f} ms CPU"
    )
    print(f"  ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
    except Exception:  # report any failure and exit 1
        traceback.print_exc()
        sys.exit(1)
