"""The cup scan on frames from the real pipeline: the simulated rollers roll down the cup
and, tilted, back up (screwing it round on its turntable); roller A's frames through the
tactile sensor are laid along the roller's normal, the two passes aligned and wrapped on
the cylinder; judged against the cup's true surface."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from trrg_bt.drivers.sim.harness import grasp, make_sim, move_by
from trrg_bt.drivers.sim.scorers.scan import cup_surface_in_scan_frame, score_cup_scan
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.tick_loop import tick
from trrg_bt.sensors.scan.patch_grid import PatchGrid
from trrg_bt.sensors.scan.ply import read_ply
from trrg_bt.sensors.scan.recording import SURFACE_SCANNER
from trrg_bt.sensors.scan.surface_points import lift_along_normal
from trrg_bt.sensors.scan.surface_scan import align_passes, finish_surface, unrolled_points
from trrg_bt.sensors.tactile_sensor import TactileSensor

pytestmark = pytest.mark.slow

TREES = Path(__file__).resolve().parents[1] / "trees"

SEED = 9  # its logo faces roller A within a degree
SPEED_RAD_S = 0.75
TRAVERSE_S = 1.2  # 18 mm down, then up: over the logo's top bar and stem
TILT_RAD = math.radians(5.0)


@pytest.fixture(scope="module")
def cup_scan(sim_calibration):
    """A recording of roller A's two passes, and the cup's true surface in its frame."""
    backend = make_sim("cup_turntable", SEED)
    sensor = TactileSensor(backend, "A")
    recording = SURFACE_SCANNER.new_recording("A")
    move_by(backend, (0.0, 0.0, 0.012), speed_m_s=0.05)
    grasp(backend, 6.0, settle_s=0.5)
    hand, arm = backend.devices.hand, backend.devices.arm

    def record(b):
        fingers = b.devices.hand.read().fingers
        width = sum(f.grip_position_m for f in fingers.values())
        a = fingers["A"]
        recording.read_roller(b.clock.now_s(), a.roller_angle_rad, a.pivot_rad, width)
        frame = sensor.poll(b.clock.now_s())
        if frame is not None:
            recording.add(frame)

    truth = backend.ground_truth()
    start = dict(
        turned=math.atan2(truth.objects["cup"].rotation[1, 0], truth.objects["cup"].rotation[0, 0]),
        along=truth.tcp_pose.position_m[1] - truth.objects["cup"].position_m[1],
        up=truth.tcp_pose.position_m[2]
        - backend.config.hand.roller_center_z_m
        - truth.objects["cup"].position_m[2],
    )
    for sign in (1.0, -1.0):
        pose = arm.read().tcp_pose
        drop_m = sign * SPEED_RAD_S * 0.020 * TRAVERSE_S
        target = (pose.position_m[0], pose.position_m[1], pose.position_m[2] - drop_m)
        arm.move_linear(Pose(target, pose.rotation_rad), SPEED_RAD_S * 0.020, 1.0)
        hand.A.command_roller_velocity(sign * SPEED_RAD_S)
        hand.B.command_roller_velocity(-sign * SPEED_RAD_S)
        tick(backend, TRAVERSE_S, each=record)
        hand.A.command_roller_velocity(0.0)
        hand.B.command_roller_velocity(0.0)
        hand.A.command_pivot(TILT_RAD)
        hand.B.command_pivot(TILT_RAD)
        tick(backend, 0.3, each=record)
        recording.next_pass()
    turned_by = math.atan2(
        backend.ground_truth().objects["cup"].rotation[1, 0],
        backend.ground_truth().objects["cup"].rotation[0, 0],
    )
    backend.close()
    cup = backend.config.objects[0]
    surface = cup_surface_in_scan_frame(cup, start["turned"], start["along"], start["up"])
    return recording, cup, surface, turned_by - start["turned"]


def test_a_pixel_is_laid_along_the_rollers_normal_as_deep_as_it_was_pressed():
    grid = PatchGrid(251, 454)
    depth = np.zeros((251, 454))
    depth[125, 227] = depth[40, 100] = 0.5
    points, rows, cols, pressed = lift_along_normal(depth, grid)
    assert len(points) == 2
    u, v = grid.pixel_to_uv(cols, rows)
    geometry = grid.geometry
    surface = geometry.point(u, v)
    np.testing.assert_allclose(np.linalg.norm(surface - points, axis=1), 0.5e-3)
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", surface - points, geometry.normal(u, v)), 0.5e-3
    )


def test_the_tilted_pass_screws_the_cup_round(cup_scan):
    *_, turned_rad = cup_scan
    expected = SPEED_RAD_S * 0.020 * TRAVERSE_S * math.tan(TILT_RAD) / cup_scan[1].outer_radius_m
    assert abs(turned_rad) == pytest.approx(expected, rel=0.3)


def test_the_point_cloud_lies_on_the_cups_surface(cup_scan, tmp_path):
    recording, cup, (truth, on_logo), _ = cup_scan
    result = finish_surface(recording, tmp_path, "cup")
    score = score_cup_scan(result.points_m, truth, on_logo)
    assert result.radius_m == pytest.approx(cup.outer_radius_m, abs=0.001)
    assert score.accuracy_mm < 0.5, score.detail()
    assert score.coverage > 0.5, score.detail()
    assert score.logo_coverage > 0.2, score.detail()
    points, _ = read_ply(result.files["cloud"])
    assert len(points) == len(result.points_m)


def test_aligning_the_passes_finds_a_pass_misplaced_round_the_cup(cup_scan):
    """The second pass put 1.5 mm further round the cup than the pivot says (the turntable
    turned less): the passes' cross-correlation moves it back."""
    recording, *_ = cup_scan
    across, along, relief, pass_of = unrolled_points(recording)
    right = align_passes(across, along, relief, pass_of)[1]
    misplaced = across + np.where(pass_of == 1, 1.5, 0.0)
    found = align_passes(misplaced, along, relief, pass_of)[1]
    assert found[0] - right[0] == pytest.approx(-1.5, abs=0.25)
    assert found[1] == pytest.approx(right[1], abs=0.25)


def test_the_tree_climbs_as_far_and_as_fast_as_the_hand_on_the_tilted_way_up():
    """At the tilt the rollers' surface climbs by cos(tilt) of its travel: the way up turns
    the rollers that much further and faster, or the scan, placed by their travel, creeps
    down the cup every cycle (0.17 mm at 5 deg) while the arm brings the hand back."""
    tree = yaml.safe_load((TREES / "scan_cup.yaml").read_text())
    bb = tree["blackboard"]
    radius_m = 0.020
    cos_tilt = math.cos(bb["tilt_rad"])
    assert -bb["down_m"][2] == pytest.approx(radius_m * bb["traverse_angle_rad"], rel=1e-3)
    assert bb["up_m"][2] == pytest.approx(radius_m * bb["up_angle_rad"] * cos_tilt, rel=1e-3)
    assert bb["hand_speed_m_s"] == pytest.approx(radius_m * bb["down_speed_rad_s"], rel=1e-3)
    assert bb["hand_speed_m_s"] == pytest.approx(
        -radius_m * bb["up_speed_rad_s"] * cos_tilt, rel=1e-3
    )
