"""The marker geometry in a sensor's calibration: written by the reference stage, read with
the rest, used by the pipeline; a calibration made before it existed still works, and a
damaged file names the command that makes it again."""

from __future__ import annotations

import shutil

import pytest

from trrg_bt.drivers.sim.tactile.camera import sensor_fingerprint
from trrg_bt.sensors.calibration.directory import (
    MARKERS_FILE,
    CalibrationMissing,
    SensorCalibration,
    sensor_dir,
)
from trrg_bt.sensors.pipeline import TRACK_THRESHOLD_PER_PITCH, TactilePipeline


@pytest.fixture(scope="module")
def directory(sim_calibration):
    return sensor_dir("sim", sensor_fingerprint(), "A", sim_calibration)


def test_the_reference_stage_stores_this_hands_marker_geometry(directory):
    calibration = SensorCalibration.load(directory, "A", "sim")
    geometry = calibration.markers
    assert geometry is not None
    assert geometry.diameter_px == pytest.approx(0.7 * calibration.px_per_mm, rel=0.15)
    assert geometry.pitch_px == pytest.approx(1.96 * calibration.px_per_mm, rel=0.05)
    assert geometry.darkness > 0.8
    pipeline = TactilePipeline(calibration)
    assert pipeline.marker_geometry == geometry
    assert pipeline.track_threshold_px == TRACK_THRESHOLD_PER_PITCH * geometry.pitch_px


def test_a_calibration_without_the_geometry_measures_it_from_its_references(directory, tmp_path):
    old = tmp_path / "A"
    shutil.copytree(directory, old)
    (old / MARKERS_FILE).unlink()
    SensorCalibration.check(old, "sim")  # still a usable calibration
    calibration = SensorCalibration.load(old, "A", "sim")
    assert calibration.markers is None
    stored = SensorCalibration.load(directory, "A", "sim").markers
    measured = TactilePipeline(calibration).marker_geometry
    assert measured == stored  # the same references, the same measure


def test_a_damaged_geometry_file_names_the_stage_to_run_again(directory, tmp_path):
    broken = tmp_path / "A"
    shutil.copytree(directory, broken)
    (broken / MARKERS_FILE).write_text('{"format_version": 1, "diameter_px": 5.0}')
    for check in (
        lambda: SensorCalibration.check(broken, "sim"),
        lambda: SensorCalibration.load(broken, "A", "sim"),
    ):
        with pytest.raises(CalibrationMissing, match="trrg-calibrate reference --backend sim"):
            check()
