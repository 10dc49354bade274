"""Parallax: the marker motion that indentation alone shows through the oblique mirror view.

The tactile camera sees the gel at an angle, so a marker pressed into the roller with no
load along the surface still appears to move in the unwarped image, by P(u, v) x depth
(`trrg_bt.sensors.parallax`); left in, that motion reads as shear, and the pipeline takes
it off. The simulator's renderer draws the parallax physically, and perception never sees
its parameters (it calibrates its own camera from checkerboard images), so these tests
judge the calibrated field against rendered frames:

- a press without load: the markers' measured motion is what the field predicts from the
  true depth, and what is left once it is taken off is a small fraction of it;
- the field's shape: nothing without depth, linear in depth, larger where the view is more
  oblique (towards the patch's edges around the roller, and up the roller away from the
  camera at the bottom end);
- end to end: a grasp of the pen with (almost) no tangential load reads little shear
  along the roller.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from trrg_bt.drivers.sim.harness import grasp, make_sim
from trrg_bt.drivers.sim.tactile.camera import GRID_SHAPE, sensor_fingerprint, shared_renderer
from trrg_bt.hal.tick_loop import tick
from trrg_bt.sensors import markers
from trrg_bt.sensors.calibration.directory import SensorCalibration, sensor_dir
from trrg_bt.sensors.parallax import ParallaxField
from trrg_bt.sensors.roller_print import gel_region
from trrg_bt.sensors.tactile_sensor import TactileSensor
from trrg_bt.sensors.unwarp import Unwarper

FINGER = "A"  # the pressed-frame tests use this finger's calibrated camera
PEAK_DEPTH_MM = 0.4
BUMP_SIGMA_MM = 3.0  # a broad, smooth press: ~15 markers above 30 % of its peak
INSIDE_FRACTION = 0.3  # markers where the true depth exceeds this fraction of the peak
MATCH_RADIUS_MM = 0.75  # nearest-neighbour matching, under half the 1.6-2 mm marker pitch
# The markers pressed 0.12-0.4 mm deep appear to move 0.42-1.37 px on average (measured;
# least at the bottom end, which the camera sees most nearly head-on), those away from the
# press 1e-4 px. 0.3 px (0.04 mm, ~0.35 N of phantom shear at the calibrated ~9.4 N/mm) is
# parallax worth removing and far above the detection's jitter.
MIN_PARALLAX_PX = 0.3
MAX_RESIDUAL_FRACTION = 0.25  # measured 0.04-0.05 of the uncorrected motion
# Press centres: (mm along the roller from mid-length, degrees around it).
PRESSES = {
    "centre": (0.0, 0.0),
    "+v edge": (0.0, 35.0),
    "-v edge": (0.0, -35.0),
    "bottom end, +v": (-20.0, 20.0),
    "top end, -v": (20.0, -20.0),
}


# --- fixtures and helpers -----------------------------------------------------------------
@pytest.fixture(scope="module")
def calibration(sim_calibration) -> SensorCalibration:
    directory = sensor_dir("sim", sensor_fingerprint(), FINGER, sim_calibration)
    return SensorCalibration.load(directory, FINGER, "sim")


@pytest.fixture(scope="module")
def unwarper(calibration) -> Unwarper:
    return Unwarper(calibration.camera, px_per_mm=calibration.px_per_mm)


@pytest.fixture(scope="module")
def field(unwarper) -> ParallaxField:
    return ParallaxField(unwarper)


@pytest.fixture(scope="module")
def region(unwarper) -> np.ndarray:
    return gel_region(unwarper.visible_mask, unwarper.px_per_mm)


@pytest.fixture(scope="module")
def flat_markers_px(unwarper, region) -> np.ndarray:
    return markers.detect(rendered(unwarper, None), mask=region)


def rendered(unwarper: Unwarper, depth_m: np.ndarray | None) -> np.ndarray:
    """The unwarped frame of the gel pressed `depth_m` deep, without load: no shear, roller
    at angle 0, no noise, no JPEG (only the geometry differs between frames)."""
    raw = shared_renderer().render(depth_m, None, 0.0, rng=None, jpeg_quality=None)
    return unwarper(raw)


def bump_depth_m(centre: tuple[float, float], peak_mm: float = PEAK_DEPTH_MM) -> np.ndarray:
    """A Gaussian press on the simulator's patch grid, centred (mm along, deg around)."""
    optics = shared_renderer().optics
    u, v = np.meshgrid(*optics.patch_grid(*GRID_SHAPE), indexing="ij")
    along_mm = u * optics.roller.r0_m * 1000 - centre[0]
    around_mm = (v - math.radians(centre[1])) * optics.roller.radius_at(u) * 1000
    depth_mm = peak_mm * np.exp(-(along_mm**2 + around_mm**2) / (2 * BUMP_SIGMA_MM**2))
    return np.where(depth_mm > 1e-4, depth_mm, 0.0) / 1000  # cut at 0.1 um, as the sim does


def unwarped_depth_mm(depth_m: np.ndarray, unwarper: Unwarper) -> np.ndarray:
    """The true depth (mm) at every unwarped pixel: the patch grid interpolated
    bilinearly, as the renderer samples it."""
    grid = shared_renderer().optics.patch_grid(*depth_m.shape)
    sample = RegularGridInterpolator(grid, depth_m * 1000, bounds_error=False, fill_value=0.0)
    return sample(np.stack([unwarper.u_grid_rad, unwarper.v_grid_rad], axis=-1))


def depth_at(positions_px: np.ndarray, depth_mm: np.ndarray) -> np.ndarray:
    col, row = np.round(positions_px).astype(int).T
    return depth_mm[row, col]


def marker_motion(flat_px, unwarper, region, depth_m) -> markers.MarkerTrack:
    """Where the flat frame's markers went in the pressed frame (nearest neighbour)."""
    pressed_px = markers.detect(rendered(unwarper, depth_m), mask=region)
    return markers.track_nearest(flat_px, pressed_px, MATCH_RADIUS_MM * unwarper.px_per_mm)


def mean_length(vectors: np.ndarray) -> float:
    return float(np.linalg.norm(vectors, axis=1).mean())


# --- a press without load -----------------------------------------------------------------
@pytest.mark.parametrize("centre", PRESSES.values(), ids=PRESSES.keys())
def test_a_press_without_load_moves_no_marker_once_parallax_is_removed(
    centre, unwarper, field, region, flat_markers_px
):
    depth_m = bump_depth_m(centre)
    track = marker_motion(flat_markers_px, unwarper, region, depth_m)
    depth_mm = unwarped_depth_mm(depth_m, unwarper)
    inside = depth_at(flat_markers_px, depth_mm) > INSIDE_FRACTION * PEAK_DEPTH_MM
    assert inside.sum() >= 8 and track.matched[inside].all()
    seen_px = track.displacement_px[inside]
    left_px = seen_px - field.displacement_px(flat_markers_px[inside], depth_mm)
    assert mean_length(seen_px) > MIN_PARALLAX_PX  # the parallax is there to remove
    assert mean_length(left_px) < MAX_RESIDUAL_FRACTION * mean_length(seen_px)


# --- the field's shape --------------------------------------------------------------------
def test_no_depth_no_parallax(field, unwarper, flat_markers_px):
    flat_mm = np.zeros((unwarper.rows, unwarper.cols))
    assert not field.displacement_px(flat_markers_px, flat_mm).any()


def test_parallax_is_linear_in_depth(field, unwarper, region, flat_markers_px):
    """The field's prediction doubles with the depth, and so does the rendered motion."""
    centre = PRESSES["+v edge"]
    shallow_m, deep_m = bump_depth_m(centre, PEAK_DEPTH_MM / 2), bump_depth_m(centre)
    shallow_mm = unwarped_depth_mm(shallow_m, unwarper)
    predicted_px = field.displacement_px(flat_markers_px, shallow_mm)
    doubled_px = field.displacement_px(flat_markers_px, 2 * shallow_mm)
    assert np.abs(predicted_px).max() > MIN_PARALLAX_PX
    assert np.allclose(doubled_px, 2 * predicted_px)

    inside = depth_at(flat_markers_px, shallow_mm) > INSIDE_FRACTION * PEAK_DEPTH_MM / 2
    shallow = marker_motion(flat_markers_px, unwarper, region, shallow_m).displacement_px
    deep = marker_motion(flat_markers_px, unwarper, region, deep_m).displacement_px
    shallow, deep = shallow[inside], deep[inside]
    gain = np.sum(deep * shallow) / np.sum(shallow * shallow)  # least squares deep ~ g shallow
    assert gain == pytest.approx(2.0, rel=0.1)  # measured 2.008


def test_parallax_grows_where_the_view_is_more_oblique(field, unwarper, region):
    """Around the roller, away from the patch's middle line, at every position along it;
    along the roller, towards the top end (the camera looks up from the bottom end)."""
    size = np.linalg.norm(field.px_per_depth_mm, axis=-1)  # px per mm of depth
    v_deg = np.degrees(unwarper.v_grid_rad[:, 0])
    offsets_deg = np.arange(0, 36, 5)
    for side in (1, -1):
        rows = [int(np.argmin(np.abs(v_deg - side * a))) for a in offsets_deg]
        cols = np.flatnonzero(region[rows].all(axis=0))
        assert len(cols) > 0.8 * unwarper.cols
        profile = size[np.ix_(rows, cols)]  # offsets x columns
        assert (np.diff(profile, axis=0) > 0).all()
        assert (profile[-1] > 1.1 * profile[0]).all()
    for row in np.flatnonzero(region.any(axis=1)):
        cols = np.flatnonzero(region[row])
        assert size[row, cols[-1]] > 2 * size[row, cols[0]]
    middle = int(np.argmin(np.abs(v_deg)))
    assert (np.diff(size[middle, region[middle]]) > 0).all()


# --- end to end ---------------------------------------------------------------------------
# |shear_n - truth| along the roller, mean over a grasp's frames, for seeds 1, 3, 5 whose
# grasps carry at most 0.09 N (A) and 0.13 N (B) along the roller. Measured with the
# correction: A 0.14-0.25 N, B 0.23-0.36 N; without it (same calibration): A 0.54-0.74 N,
# B 0.67-0.77 N. What is left comes from the photometric depth, which under the pen's long
# contact is low (about half the truth at B's markers, and at A's for seeds 1 and 3; with
# the true depth, A reads within 0.01-0.03 N on seeds 1 and 3), so part of the parallax stays.
SHEAR_ERROR_BOUND_N = {"A": 0.35, "B": 0.5}
UNLOADED_N = 0.2  # what counts as no tangential load along the roller


def frames_after(backend, sensors, duration_s: float) -> dict[str, list]:
    """Every fresh frame of each finger while ticking for `duration_s`."""
    frames = {finger: [] for finger in sensors}

    def poll(b):
        for finger, sensor in sensors.items():
            frame = sensor.poll(b.clock.now_s())
            if frame is not None and not frame.quality.stale:
                frames[finger].append(frame)

    tick(backend, duration_s, each=poll)
    return frames


def true_along_n(backend, finger: str, frame) -> float:
    truth = backend.devices.cameras[finger].truth
    return next(c for c in truth if c.sequence == frame.sequence).tangential_force_n[0]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 3, 5])
def test_a_pen_grasp_without_tangential_load_reads_little_shear_along_the_roller(
    seed, sim_calibrated
):
    backend = make_sim("pen", seed, ideal_hand=True, undisturbed=True)  # no tangential load
    sensors = {f: TactileSensor(backend, f) for f in ("A", "B")}
    grasp(backend, 5.0, settle_s=0.6)
    for finger, frames in frames_after(backend, sensors, 0.2).items():
        assert len(frames) >= 4 and all(frame.contact for frame in frames), finger
        true_n = np.array([true_along_n(backend, finger, frame) for frame in frames])
        read_n = np.array([frame.shear_n[0] for frame in frames])
        assert np.abs(true_n).max() < UNLOADED_N, (finger, true_n)  # the premise
        error_n = float(np.abs(read_n - true_n).mean())
        assert error_n < SHEAR_ERROR_BOUND_N[finger], (finger, read_n, true_n)
