"""The credit-card scan on frames from the real pipeline: the simulated card fed between
the rollers, roller A's raw frames through the tactile sensor, stacked, filled, sharpened,
written; judged against the card's true relief."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from trrg_bt.drivers.sim.config import CreditCardConfig
from trrg_bt.drivers.sim.harness import grasp, make_sim
from trrg_bt.drivers.sim.scorers.scan import card_line_column, card_relief_m, score_card_scan
from trrg_bt.hal.tick_loop import tick
from trrg_bt.sensors.scan.marker_fill import fill_markers
from trrg_bt.sensors.scan.patch_grid import PatchGrid
from trrg_bt.sensors.scan.ply import read_ply
from trrg_bt.sensors.scan.recording import SURFACE_SCANNER
from trrg_bt.sensors.scan.sharpening import relief_mm
from trrg_bt.sensors.scan.stacking import stack_strip
from trrg_bt.sensors.tactile_sensor import TactileSensor

pytestmark = pytest.mark.slow

SEED = 1
GRIP_N = 8.0
FEED_RAD_S = 0.6
FEED_S = 1.4  # 17 mm of card: the digit line passes the contact in every seed


@pytest.fixture(scope="module")
def card_scan(sim_calibration):
    """A recording of roller A's frames as the card is fed up, and the card's config."""
    backend = make_sim("credit_card", SEED)
    sensor = TactileSensor(backend, "A")
    recording = SURFACE_SCANNER.new_recording("A")
    grasp(backend, GRIP_N, settle_s=0.5)

    def record(b):
        finger = b.devices.hand.read().fingers["A"]
        recording.read_roller(b.clock.now_s(), finger.roller_angle_rad, finger.pivot_rad)
        frame = sensor.poll(b.clock.now_s())
        if frame is not None:
            recording.add(frame)

    backend.devices.hand.A.command_roller_velocity(FEED_RAD_S)
    backend.devices.hand.B.command_roller_velocity(-FEED_RAD_S)
    tick(backend, FEED_S, each=record)
    backend.close()
    return recording, backend.config.objects[0], sensor.pipeline.unwarper


def card_score(stacked, card):
    relief = relief_mm(np.flipud(stacked.depth_mm), stacked.px_per_mm_v)
    return score_card_scan(relief, card, (stacked.px_per_mm_u, stacked.px_per_mm_v))


def test_the_patch_grid_is_the_pipelines_unwarped_layout(card_scan):
    _, _, unwarper = card_scan
    grid = PatchGrid(unwarper.rows, unwarper.cols)
    cols, rows = np.meshgrid([0, 17, unwarper.cols - 1], [0, 40, unwarper.rows - 1])
    for ours, theirs in zip(
        grid.pixel_to_uv(cols, rows), unwarper.pixel_to_uv(cols, rows), strict=True
    ):
        np.testing.assert_allclose(ours, theirs, atol=1e-12)
    assert grid.px_per_mm_u == pytest.approx(unwarper.px_per_mm_u)
    assert grid.px_per_mm_v == pytest.approx(unwarper.px_per_mm_v)


def test_the_stacked_frames_show_the_cards_digits(card_scan):
    recording, card, _ = card_scan
    assert len(recording.samples) >= 35  # 30 frames/s for 1.4 s
    score = card_score(stack_strip(recording.samples), card)
    assert score.ncc > 0.45, score.detail()
    assert score.fraction_read >= 0.75, score.detail()


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_cross_correlation_follows_a_roller_that_misreads_its_angle(card_scan, scale):
    """A roller whose angle reading is off by 20 % stretches or squeezes the stack; placing
    each frame by cross-correlation from the one before takes it out."""
    recording, card, _ = card_scan
    off = [
        dataclasses.replace(s, roller_angle_rad=s.roller_angle_rad * scale)
        for s in recording.samples
    ]
    right = card_score(stack_strip(recording.samples), card).ncc
    by_angle = card_score(stack_strip(off, refine_rows=0), card).ncc
    refined = card_score(stack_strip(off), card).ncc
    assert by_angle < right - 0.08
    assert refined > right - 0.03


def test_the_markers_are_filled_from_the_pixels_round_them(card_scan):
    recording, _, _ = card_scan
    stacked = stack_strip(recording.samples)
    grey = cv2.cvtColor(stacked.colour, cv2.COLOR_RGB2GRAY).astype(float)
    seen = stacked.coverage > 0
    under = stacked.marker_mask & seen
    ring = cv2.dilate(stacked.marker_mask.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    ring &= ~cv2.dilate(stacked.marker_mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(
        bool
    )
    ring &= seen
    assert under.sum() > 1000
    assert grey[under].mean() < grey[ring].mean() - 30  # the stacked markers are dark dots
    filled = cv2.cvtColor(fill_markers(stacked.colour, stacked.marker_mask), cv2.COLOR_RGB2GRAY)
    assert abs(filled[under].astype(float).mean() - grey[ring].mean()) < 10


def test_a_finished_strip_scan_writes_its_pictures_and_cloud(card_scan, tmp_path):
    recording, card, _ = card_scan
    result = SURFACE_SCANNER.finish(recording, "strip", tmp_path / "out", "card")
    assert set(result.files) == {"relief", "stacked", "filled", "cloud", "cloud_render"}
    picture = cv2.imread(str(result.files["relief"]), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(picture, result.image)
    points, colours = read_ply(result.files["cloud"])
    np.testing.assert_allclose(points, result.points_m, atol=1e-7)
    assert colours is not None and len(points) > 1000
    # the points' depth is the scan's: the relief stands 0.4 mm proud, read at 0.1-0.5 mm
    assert 0.1e-3 < np.percentile(points[:, 2], 99.5) < 0.6e-3
    assert card_score_of(result, card).fraction_read >= 0.75


def card_score_of(result, card):
    return score_card_scan(relief_mm(result.depth_mm, result.px_per_mm[1]), card, result.px_per_mm)


def test_a_scan_needs_frames(card_scan):
    recording, _, _ = card_scan
    empty = SURFACE_SCANNER.new_recording("A")
    with pytest.raises(ValueError, match="0 tactile frames of finger A"):
        SURFACE_SCANNER.finish(empty, "strip", "unused", "card")
    with pytest.raises(ValueError, match="scan kind 'flat'"):
        SURFACE_SCANNER.finish(recording, "flat", "unused", "card")


def _scan_of(card, missing: int, px_per_mm, cols: int = 454):
    """A scan that felt the card's digit line, centred in its columns, all but one digit."""
    truth, boxes = card_relief_m(card, px_per_mm)
    relief = truth * 1000.0
    r, c, h, w = boxes[missing]
    relief[r : r + h, c : c + w] = 0.0
    scan = np.zeros((200, cols), np.float32)
    top, left = 60, cols // 2 - truth.shape[1] // 2
    scan[top : top + truth.shape[0], left : left + truth.shape[1]] = cv2.GaussianBlur(
        relief, (0, 0), 1.5
    )
    return scan


def test_the_digits_are_read_where_the_world_put_the_line():
    """Three digits of 1000 felt: the true line matches the scan as well one digit along,
    where every digit is read against its neighbour's box; sought near where the world put
    it, the three are read."""
    card = CreditCardConfig(digits=(1, 0, 0, 0))
    px_per_mm = (8.0, 8.0)
    scan = _scan_of(card, 3, px_per_mm)
    assert score_card_scan(scan, card, px_per_mm).digits_read != (1, 0, 0, None)
    held = score_card_scan(scan, card, px_per_mm, line_column=scan.shape[1] / 2)
    assert held.digits_read[:3] == (1, 0, 0)


def test_the_digit_lines_column_is_its_place_along_the_scanning_roller():
    card = CreditCardConfig(center_m=(0.4, 0.003, 0.2), yaw_rad=0.0, digits_center_m=(0.002, 0.0))
    middle = np.array([0.4, 0.0, 0.2])
    along_y = card_line_column(card, middle, np.array([0.0, 1.0, 0.0]), 8.0, 454)
    assert along_y == pytest.approx(227 + 5.0 * 8.0)
    against_y = card_line_column(card, middle, np.array([0.0, -1.0, 0.0]), 8.0, 454)
    assert against_y == pytest.approx(227 - 5.0 * 8.0)
