"""Shared test set-up: the session's own calibration folder (tests never read or write the
user's cache), and the simulated sensors calibrated into it once, on demand."""

from __future__ import annotations

import os

import pytest

pytest_plugins = ["pytester"]


@pytest.fixture(scope="session", autouse=True)
def session_calibration_root(tmp_path_factory):
    """`TRRG_BT_CALIBRATION_DIR` set to a fresh folder for the session (commands the tests
    start inherit it): what a run calibrates on its own goes there, and a calibration in
    the user's cache, made by another version, is never read or replaced."""
    from trrg_bt.sensors.calibration.directory import CALIBRATION_DIR_ENV

    root = tmp_path_factory.mktemp("calibration")
    before = os.environ.get(CALIBRATION_DIR_ENV)
    os.environ[CALIBRATION_DIR_ENV] = str(root)
    yield root
    if before is None:
        os.environ.pop(CALIBRATION_DIR_ENV, None)
    else:
        os.environ[CALIBRATION_DIR_ENV] = before


@pytest.fixture(scope="session")
def sim_calibration(session_calibration_root):
    """Both simulated sensors calibrated from their calibration scenes (all stages) into the
    session's folder, once for every test that needs it (a run that finds no calibration
    makes the same one there, so the two never differ)."""
    from trrg_bt.drivers.sim.harness import make_sim
    from trrg_bt.runtime.launch import scene_opener
    from trrg_bt.sensors.calibration.directory import STAGES
    from trrg_bt.sensors.calibration.stages import SceneProcedures, calibrate
    from trrg_bt.sensors.tactile_sensor import TactileSensor

    root = session_calibration_root
    probe = make_sim("empty", 0)
    if TactileSensor.calibrated(probe):  # a run before made it
        return root
    ids = {f: probe.sensor_id(f) for f in ("A", "B")}
    calibrate(
        SceneProcedures(scene_opener("sim")), "sim", ids, STAGES, root, report=lambda line: None
    )
    return root


@pytest.fixture
def sim_calibrated(sim_calibration, monkeypatch):
    """Runs in this test read the session's sim calibration."""
    from trrg_bt.sensors.calibration.directory import CALIBRATION_DIR_ENV

    monkeypatch.setenv(CALIBRATION_DIR_ENV, str(sim_calibration))
    return sim_calibration
