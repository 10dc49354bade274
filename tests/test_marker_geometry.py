"""Marker geometry learned at calibration: size, pitch and darkness measured in no-contact
frames, and detection and tracking set from them, on gels with other markers (size, pitch,
ink) and at other image scales (a 320 x 240 camera unwarped at 4 px/mm), pressed and
sheared. Frames are the simulator's renderer with its marker parameters changed, unwarped
through the optics' true maps; true marker centres come from the print's layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from trrg_bt.drivers.sim.tactile.gel_variants import GelVariant, GelVariantCamera
from trrg_bt.sensors.calibration.store import CalibrationError
from trrg_bt.sensors.markers import (
    DEFAULT_BACKGROUND_PX,
    DEFAULT_DARKNESS_THRESHOLD,
    DEFAULT_MAX_AREA_PX,
    DEFAULT_MIN_AREA_PX,
    MarkerGeometry,
    detect,
    measure_geometry,
    track,
)
from trrg_bt.sensors.pipeline import TRACK_THRESHOLD_PER_PITCH
from trrg_bt.sensors.roller_print import gel_region

GELS = {
    "this hand's": GelVariant(),
    "small dots": GelVariant(diameter_mm=0.4),
    "large and sparse": GelVariant(diameter_mm=1.6, columns=32, pitch_u_mm=4.0),
    "pale ink": GelVariant(ink=0.6),
    "dense": GelVariant(diameter_mm=0.5, columns=96, pitch_u_mm=1.4),
    "320x240 camera at 4 px/mm": GelVariant(small_camera=True, px_per_mm=4.0),
    "320x240, 1 mm dots 2.5 mm apart": GelVariant(
        diameter_mm=1.0, columns=48, pitch_u_mm=2.5, small_camera=True, px_per_mm=4.0
    ),
}


class Sensor(GelVariantCamera):
    """A gel variant's camera with the region perception measures in."""

    def __init__(self, gel: GelVariant):
        super().__init__(gel)
        self.region = gel_region(self.visible_mask, gel.px_per_mm)

    def markers(self, *, interior: bool = True) -> np.ndarray:
        return self.true_centres(self.region, interior=interior)


def found_fraction(found: np.ndarray, interior: np.ndarray, every: np.ndarray, pitch_px: float):
    """(recall of the interior markers, precision against every marker, RMS px) of
    detections, a detection within a quarter pitch of a centre counting as that marker."""
    if len(found) == 0:
        return 0.0, 0.0, math.inf
    distance, _ = cKDTree(every).query(found)
    hit = distance < 0.25 * pitch_px
    to_interior, nearest = cKDTree(interior).query(found)
    recall = len(np.unique(nearest[to_interior < 0.25 * pitch_px])) / len(interior)
    return recall, float(np.mean(hit)), float(np.sqrt(np.mean(distance[hit] ** 2)))


@pytest.fixture(scope="module", params=list(GELS), ids=list(GELS))
def sensor(request) -> Sensor:
    return Sensor(GELS[request.param])


@pytest.fixture(scope="module")
def measured(sensor) -> MarkerGeometry:
    frames = [sensor.frame(seed) for seed in (1, 2)]
    return measure_geometry(frames, mask=sensor.region)


# --- measuring ------------------------------------------------------------------------------
def test_the_markers_size_and_pitch_are_measured(sensor, measured):
    gel = sensor.gel
    truth = sensor.markers()
    true_pitch = float(np.median(cKDTree(truth).query(truth, k=2)[0][:, 1]))
    assert measured.diameter_px == pytest.approx(gel.diameter_mm * gel.px_per_mm, rel=0.25)
    assert measured.pitch_px == pytest.approx(true_pitch, rel=0.05)
    # ink 0.07 on a 0.8 coating is 0.91 dark; small dots blur lighter, pale ink is lighter
    expected = 1 - gel.ink / 0.8
    assert 0.5 * expected <= measured.darkness <= 1.05 * expected


def test_this_hands_markers_give_the_default_settings():
    settings = measure_geometry(
        Sensor(GELS["this hand's"]).frame(3), mask=Sensor(GELS["this hand's"]).region
    ).detection_settings()
    assert settings["background_px"] == DEFAULT_BACKGROUND_PX
    assert settings["min_area_px"] == pytest.approx(DEFAULT_MIN_AREA_PX, rel=0.1)
    assert settings["max_area_px"] == pytest.approx(DEFAULT_MAX_AREA_PX, rel=0.1)
    assert settings["darkness_threshold"] == pytest.approx(DEFAULT_DARKNESS_THRESHOLD, rel=0.1)


# --- detection and tracking with the measured geometry ---------------------------------------
@pytest.mark.parametrize("contact", ["none", "pressed", "pressed and sheared"])
def test_detection_finds_the_markers_of_any_gel(sensor, measured, contact):
    image = sensor.frame(4, pressed=contact != "none", sheared="sheared" in contact)
    interior, every = sensor.markers(), sensor.markers(interior=False)
    if "sheared" in contact:
        interior = interior + np.column_stack([sensor.drag_px(interior), 0 * interior[:, 0]])
        every = every + np.column_stack([sensor.drag_px(every), 0 * every[:, 0]])
    found = detect(image, mask=sensor.region, geometry=measured)
    recall, precision, rms_px = found_fraction(found, interior, every, measured.pitch_px)
    assert recall >= 0.95
    assert precision >= 0.99
    # the press's parallax moves markers up to ~1.4 px at 8 px/mm; none without contact
    assert rms_px <= (0.15 if contact == "none" else 0.1 * sensor.gel.px_per_mm)


def test_the_defaults_alone_miss_markers_unlike_this_hands():
    """What the measured geometry is for: fixed settings find none of these."""
    for name in ("large and sparse", "pale ink"):
        sensor = Sensor(GELS[name])
        image = sensor.frame(5)
        assert len(detect(image, mask=sensor.region)) < 0.1 * len(sensor.markers())


def test_tracking_with_the_pitch_threshold_follows_a_pressed_sheared_gel(sensor, measured):
    reference = detect(sensor.frame(6), mask=sensor.region, geometry=measured)
    current = detect(
        sensor.frame(7, pressed=True, sheared=True), mask=sensor.region, geometry=measured
    )
    result = track(
        reference, current, threshold_px=TRACK_THRESHOLD_PER_PITCH * measured.pitch_px, seed=1
    )
    assert result.matched.mean() >= 0.95
    expected = sensor.drag_px(reference)
    core = (expected > 0.5 * sensor.peak_drag_px()) & result.matched
    assert core.sum() >= 3
    error_px = result.displacement_px[core, 0] - expected[core]
    # the drag (2-4 px), give or take the press's parallax (0.3 mm deep: ~1 px at 8 px/mm)
    assert abs(np.median(error_px)) <= 0.15 * sensor.gel.px_per_mm
    far = expected < 0.01 * sensor.peak_drag_px()
    assert np.abs(result.displacement_px[far & result.matched]).max() < 1.0


# --- the geometry as a value and a file ---------------------------------------------------------
def test_a_geometry_round_trips_through_its_file(tmp_path):
    geometry = MarkerGeometry(5.5, 15.7, 0.9)
    assert MarkerGeometry.load(geometry.save(tmp_path / "markers.json")) == geometry
    (tmp_path / "bad.json").write_text(
        '{"format_version": 1, "diameter_px": 20.0, "pitch_px": 15.0, "darkness": 0.9}'
    )
    with pytest.raises(CalibrationError, match="under the pitch"):
        MarkerGeometry.load(tmp_path / "bad.json")
    (tmp_path / "old.json").write_text('{"format_version": 7, "diameter_px": 5.0}')
    with pytest.raises(CalibrationError, match="format 7; this code reads format 1"):
        MarkerGeometry.load(tmp_path / "old.json")


def test_impossible_geometries_and_markerless_images_are_refused():
    with pytest.raises(ValueError, match="darkness"):
        MarkerGeometry(5.0, 16.0, 1.5)
    with pytest.raises(ValueError, match="finite"):
        MarkerGeometry(math.nan, 16.0, 0.9)
    with pytest.raises(ValueError, match="no lattice of markers"):
        measure_geometry(np.full((200, 300, 3), 128, np.uint8))
    with pytest.raises(ValueError, match="H x W x 3 or H x W"):
        measure_geometry(np.zeros((20, 20, 4), np.uint8))
