"""Shared test set-up: the simulated sensors calibrated once per session, on demand."""

from __future__ import annotations

import pytest

pytest_plugins = ["pytester"]


@pytest.fixture(scope="session")
def sim_calibration(tmp_path_factory):
    """Both simulated sensors calibrated from their calibration scenes (all stages) into a
    fresh directory, once for every test that needs it; set `TRRG_BT_CALIBRATION_DIR`
    to it (the `sim_calibrated` fixture does)."""
    from trrg_bt.drivers.sim.harness import make_sim
    from trrg_bt.runtime.launch import scene_opener
    from trrg_bt.sensors.calibration.directory import STAGES
    from trrg_bt.sensors.calibration.stages import SceneProcedures, calibrate

    root = tmp_path_factory.mktemp("calibration")
    probe = make_sim("empty", 0)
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
