"""The scan nodes on the mock backend: `record_scan` keeps each new frame with the roller
angle at its capture, `write_scan` makes and writes the scan and publishes it, the
recorder logs its picture and points; and what they say when there is nothing to scan."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from trrg_bt.hal.sensor import Sensor
from trrg_bt.hal.tactile_frame import TactileFrame
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime import launch
from trrg_bt.runtime.runner import RunConfig, run_tree
from trrg_bt.sensors.scan.patch_grid import PatchGrid
from trrg_bt.sensors.scan.recording import ScanResult
from trrg_bt.sensors.scan.samples import BAND_HALF_WIDTH_MM, KEPT_HALF_WIDTH_MM
from trrg_bt.testing import make_backend, run_yaml
from trrg_bt.tree.blackboard import Blackboard
from trrg_bt.tree.builder import build
from trrg_bt.tree.loader import load_text

ROWS, COLS = 251, 454  # the pipeline's unwarped patch
LATENCY_S = 0.025
STRIPE_PERIOD_RAD = 0.05  # ridges round the roller, fixed to its surface

SCAN_TREE = """
version: 1
main: scan
trees:
  scan:
    sequence:
      children:
        - parallel:
            policy: success_on_one
            children:
              - record_scan: {finger: A, scan: bars}
              - roll: {finger: A, speed_rad_s: 1.0, duration_s: 0.6}
        - stop_rollers: {}
        - write_scan: {scan: bars, kind: strip, output_dir: "%s"}
"""


class RollingBars(Sensor):
    """Frames of finger A every third tick, a camera latency old, whose depth shows ridges
    across the band round the contact line that travel with the roller's measured angle."""

    key = "/tactile/A"

    def __init__(self, backend):
        self.hand = backend.devices.hand
        self.grid = PatchGrid(ROWS, COLS)
        self.polls = 0
        self.angles: list[tuple[float, float]] = []  # (time, roller angle) at each poll

    def poll(self, now_s: float) -> TactileFrame | None:
        angle = self.hand.read().fingers["A"].roller_angle_rad
        self.angles.append((now_s, angle))
        self.polls += 1
        if self.polls % 3:
            return None
        capture_s = now_s - LATENCY_S
        then = float(np.interp(capture_s, *zip(*self.angles, strict=True)))
        u, v = self.grid.uv_grid()
        # a surface point at roller longitude w is seen at v = w - angle
        ridges = np.cos(2 * math.pi * (v + then) / STRIPE_PERIOD_RAD) > 0.5
        depth = np.where(ridges & (np.abs(v) < 0.15) & (np.abs(u) < 0.1), 0.2, 0.0)
        return TactileFrame("A", capture_s, self.polls, contact=True, depth_mm=depth)


BACK_AND_FORTH_TREE = """
version: 1
main: scan
trees:
  scan:
    parallel:
      policy: success_on_one
      children:
        - record_scan: {finger: A, scan: bars, new_pass_on_reverse: true}
        - sequence:
            children:
              - roll: {finger: A, speed_rad_s: 1.0, duration_s: 0.4}
              - roll: {finger: A, speed_rad_s: -1.0, duration_s: 0.4}
              - roll: {finger: A, speed_rad_s: 1.0, duration_s: 0.4}
"""


def run_scan(tmp_path, observers=(), tree_text=None):
    plugins = load_plugins()
    backend = make_backend(plugins, "card_deck", 0)
    catalogue = launch.catalogue(plugins)
    text = textwrap.dedent(tree_text or SCAN_TREE % (tmp_path / "scans"))
    tree = build(load_text(text, catalogue, "<test>"), catalogue)
    sensor = RollingBars(backend)
    board = Blackboard()
    result = run_tree(
        tree,
        backend,
        [sensor],
        RunConfig(timeout_s=5.0),
        observers,
        launch.make_controllers(plugins),
        board,
    )
    backend.close()
    return result, board, sensor


def test_each_frame_is_kept_once_with_the_roller_angle_at_its_capture(tmp_path):
    result, board, sensor = run_scan(tmp_path)
    assert result.outcome == "success", result.message
    recording = board.get("/scan/bars/recording")
    times, angles = zip(*sensor.angles, strict=True)
    assert len(recording.samples) == pytest.approx(sensor.polls / 3, abs=1)
    for sample in recording.samples:
        assert sample.roller_angle_rad == pytest.approx(
            np.interp(sample.capture_time_s, times, angles), abs=1e-9
        )
    assert recording.samples[-1].roller_angle_rad > 0.5


def test_a_sample_keeps_only_the_rows_round_the_contact_line(tmp_path):
    result, board, sensor = run_scan(tmp_path)
    assert result.outcome == "success", result.message
    sample = board.get("/scan/bars/recording").samples[0]
    rows, cols = sample.patch_shape
    grid = PatchGrid(rows, cols)
    first, last = grid.band_rows(KEPT_HALF_WIDTH_MM)
    assert 0 < first < last < rows and sample.depth_mm.shape == (last - first, cols)
    assert sample.depth_mm.dtype == np.float32 and sample.unwarped is None  # the sensor sends none
    band = grid.band_rows(BAND_HALF_WIDTH_MM)
    assert sample.depth_rows(*band).shape == (band[1] - band[0], cols)
    with pytest.raises(ValueError, match="the sample kept"):
        sample.depth_rows(0, rows)


def test_a_roller_turning_back_starts_a_new_pass(tmp_path):
    result, board, _ = run_scan(tmp_path, tree_text=BACK_AND_FORTH_TREE)
    assert result.outcome == "success", result.message
    samples = board.get("/scan/bars/recording").samples
    passes = [s.pass_index for s in samples]
    assert passes == sorted(passes) and set(passes) == {0, 1, 2}
    for index in (0, 1, 2):
        angles = [s.roller_angle_rad for s in samples if s.pass_index == index]
        steps = np.diff(angles)
        # each pass turns one way (its first frames may still be the turn's last ones)
        assert np.count_nonzero(np.sign(steps[3:]) != np.sign(steps[-1])) == 0


def test_written_scan_has_the_ridges_at_their_pitch_and_is_published(tmp_path):
    _, board, _ = run_scan(tmp_path)
    scan = board.get("/scan/bars")
    assert isinstance(scan, ScanResult)
    assert all(path.exists() for path in scan.files.values())
    assert {p.name for p in scan.files.values()} >= {"bars.png", "bars.ply", "bars_cloud.png"}
    # the ridges stay put in the stack: its middle column is a square wave of the pitch
    column = scan.depth_mm[:, COLS // 2] > 0.1
    rises = np.nonzero(np.diff(column.astype(int)) == 1)[0]
    pitch_rows = STRIPE_PERIOD_RAD / PatchGrid(ROWS, COLS).dv_rad
    assert len(rises) >= 8
    np.testing.assert_allclose(np.diff(rises[1:-1]), pitch_rows, atol=1.0)  # edges: part seen
    # a stack of sharp ridges, not a smear: as deep as a frame's
    assert np.percentile(scan.depth_mm[scan.depth_mm > 0], 90) == pytest.approx(0.2, abs=0.02)


def test_the_recording_logs_the_scans_picture_and_points(tmp_path):
    from rerun.chunk import RrdReader

    from trrg_bt.tools.recorder import RerunRecorder

    path = tmp_path / "scan.rrd"
    run_scan(tmp_path, observers=[RerunRecorder(path)])
    entities = {chunk.entity_path for chunk in RrdReader(path).stream()}
    assert {"/scan/bars/image", "/scan/bars/points"} <= entities


def test_write_scan_fails_saying_why_when_there_are_no_depth_frames(tmp_path):
    plugins = load_plugins()
    backend = make_backend(plugins, "card_deck", 0)
    text = SCAN_TREE % (tmp_path / "scans")
    result, board = run_yaml(text, backend, plugins=plugins)
    backend.close()
    assert result.outcome == "failure"
    assert "scan 'bars' not made" in result.message
    assert "0 tactile frames of finger A" in result.message
    assert board.get("/scan/bars") is None
    assert not (tmp_path / "scans" / "bars.png").exists()


def test_write_scan_without_record_scan_says_what_to_run(tmp_path):
    plugins = load_plugins()
    backend = make_backend(plugins, "card_deck", 0)
    text = """
    version: 1
    main: t
    trees:
      t:
        write_scan: {scan: nothing}
    """
    result, _ = run_yaml(text, backend, plugins=plugins)
    backend.close()
    assert result.outcome == "failure"
    assert "no recording of scan 'nothing': run record_scan first" in result.message
