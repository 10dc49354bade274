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

import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from perception_shared import machine_facts  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from trrg_bt.drivers.sim.tactile.gel_variants import GelVariant, GelVariantCamera  # noqa: E402
from trrg_bt.sensors.markers import detect, measure_geometry, track  # noqa: E402
from trrg_bt.sensors.pipeline import TRACK_THRESHOLD_PER_PITCH  # noqa: E402
from trrg_bt.sensors.roller_print import gel_region  # noqa: E402

cv2.setNumThreads(1)

TIMED_CALLS = 100
CONTACTS = {
    "none": {},
    "press": {"pressed": True},
    "press + drag": {"pressed": True, "sheared": True},
}

GELS = {
    "this hand's: 0.7 mm, 64 x 2 mm": GelVariant(),
    "0.4 mm dots": GelVariant(diameter_mm=0.4),
    "1.0 mm dots, 48 x 2.5 mm": GelVariant(diameter_mm=1.0, columns=48, pitch_u_mm=2.5),
    "1.6 mm dots, 32 x 4 mm": GelVariant(diameter_mm=1.6, columns=32, pitch_u_mm=4.0),
    "0.5 mm dots, 96 x 1.4 mm": GelVariant(diameter_mm=0.5, columns=96, pitch_u_mm=1.4),
    "ink 0.45 (0.44 dark)": GelVariant(ink=0.45),
    "ink 0.6 (0.25 dark)": GelVariant(ink=0.6),
    "320 x 240 at 4 px/mm": GelVariant(small_camera=True, px_per_mm=4.0),
    "320 x 240, 1.0 mm, 48 x 2.5 mm": GelVariant(
        diameter_mm=1.0, columns=48, pitch_u_mm=2.5, small_camera=True, px_per_mm=4.0
    ),
    "320 x 240, ink 0.45": GelVariant(ink=0.45, small_camera=True, px_per_mm=4.0),
}


class Sensor(GelVariantCamera):
    """A gel variant's camera with the region perception measures in."""

    def __init__(self, gel: GelVariant):
        super().__init__(gel)
        self.region = gel_region(self.visible_mask, gel.px_per_mm)


def found(sensor: Sensor, image: np.ndarray, contact: str, pitch_px: float, **settings):
    """(recall, precision) of one detection."""
    xy = detect(image, mask=sensor.region, **settings)
    interior = sensor.true_centres(sensor.region)
    every = sensor.true_centres(sensor.region, interior=False)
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
            image = sensor.frame(seed, **CONTACTS[contact])
            r0, p0 = found(sensor, image, contact, geometry.pitch_px)
            r1, p1 = found(sensor, image, contact, geometry.pitch_px, geometry=geometry)
            cells.append(f"{r0:4.2f}/{p0:4.2f} -> {r1:4.2f}/{p1:4.2f}")
        reference = detect(sensor.frame(6), mask=sensor.region, geometry=geometry)
        current = detect(
            sensor.frame(7, **CONTACTS["press + drag"]), mask=sensor.region, geometry=geometry
        )
        result = track(
            reference, current, threshold_px=TRACK_THRESHOLD_PER_PITCH * geometry.pitch_px
        )
        drag = sensor.drag_px(reference)
        core = (drag > 0.5 * sensor.peak_drag_px()) & result.matched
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
