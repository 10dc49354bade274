"""The simulated UR5e TCP: trapezoidal moves, twists, servoing, wrist turns, stops, limits.

Every check also reads the flange body in MuJoCo: the prescribed joint must put the
simulated hand exactly where the arm says the TCP is.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trrg_bt.drivers.sim.harness import make_sim
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hand_model.limits import MAX_TCP_SPEED_M_S
from trrg_bt.hand_model.rotations import (
    quat_matrix,
    rotate_about_z,
    rotation_matrix,
    rotation_vector,
)


def flange_matches_the_arm(backend) -> None:
    body = backend.model.body("flange").id
    pose = backend.devices.arm.read().tcp_pose
    np.testing.assert_allclose(backend.data.xpos[body], pose.position_m, atol=1e-6)
    np.testing.assert_allclose(
        quat_matrix(backend.data.xquat[body]), rotation_matrix(pose.rotation_rad), atol=1e-6
    )


def speeds_during(backend, duration_s: float) -> list[float]:
    speeds = []
    tick(
        backend,
        duration_s,
        each=lambda b: speeds.append(float(np.linalg.norm(b.devices.arm.read().tcp_speed[:3]))),
    )
    return speeds


def test_move_linear_is_trapezoidal_and_lands_on_the_target():
    backend = make_sim("empty")
    arm = backend.devices.arm
    start = arm.read().tcp_pose
    target = Pose(tuple(np.add(start.position_m, (0.1, 0.05, -0.05))), start.rotation_rad)
    arm.move_linear(target, speed_m_s=0.2, accel_m_s2=1.0)
    speeds = speeds_during(backend, 1.2)
    assert max(speeds) == pytest.approx(0.2, abs=1e-6)  # cruises at the commanded speed
    assert speeds[5] == pytest.approx(0.06, abs=0.011)  # accelerating at 1 m/s^2
    end = arm.read()
    assert not end.moving and end.tcp_speed == (0.0,) * 6
    assert end.tcp_pose.position_m == pytest.approx(target.position_m, abs=1e-12)
    flange_matches_the_arm(backend)


def test_speed_and_acceleration_above_the_ur5e_limits_are_clamped():
    backend = make_sim("empty")
    arm = backend.devices.arm
    start = arm.read().tcp_pose
    target = Pose(tuple(np.add(start.position_m, (0.0, 0.4, 0.0))), start.rotation_rad)
    arm.move_linear(target, speed_m_s=5.0, accel_m_s2=50.0)
    speeds = speeds_during(backend, 0.8)
    assert max(speeds) == pytest.approx(MAX_TCP_SPEED_M_S, abs=1e-6)
    with pytest.raises(ValueError, match="speed_m_s must be a positive number"):
        arm.move_linear(target, speed_m_s=0.0, accel_m_s2=1.0)
    with pytest.raises(ValueError, match="reach"):
        arm.move_linear(Pose((1.0, 0.0, 0.5), start.rotation_rad), 0.1, 1.0)


def test_move_linear_turns_the_tool_with_the_progress():
    backend = make_sim("empty")
    arm = backend.devices.arm
    start = arm.read().tcp_pose
    turned = rotation_matrix(start.rotation_rad) @ rotate_about_z(0.3)
    target_rotation = tuple(rotation_vector(turned).tolist())
    target = Pose(tuple(np.add(start.position_m, (0.05, 0.0, 0.0))), target_rotation)
    arm.move_linear(target, 0.1, 1.0)
    tick(backend, 1.0)
    np.testing.assert_allclose(rotation_matrix(arm.read().tcp_pose.rotation_rad), turned, atol=1e-9)
    flange_matches_the_arm(backend)


def test_rotate_wrist_turns_about_tool_z_and_carries_the_fingers():
    backend = make_sim("empty", ideal_hand=True)
    arm = backend.devices.arm
    start = arm.read().tcp_pose
    roller = backend.scene.fingers["A"].roller_body
    radius_before = np.linalg.norm(backend.data.xpos[roller][:2] - start.position_m[:2])
    arm.rotate_wrist(math.radians(90.0), speed_rad_s=1.0)
    tick(backend, 0.1)
    assert arm.read().moving
    tick(backend, 2.0)
    end = arm.read()
    assert not end.moving
    assert end.tcp_pose.position_m == pytest.approx(start.position_m, abs=1e-12)
    expected = rotation_matrix(start.rotation_rad) @ rotate_about_z(math.radians(90.0))
    np.testing.assert_allclose(rotation_matrix(end.tcp_pose.rotation_rad), expected, atol=1e-9)
    flange_matches_the_arm(backend)
    # finger A, on tool +x, now sits on the old tool +y (world -y with the tool down)
    offset = backend.data.xpos[roller][:2] - np.array(start.position_m[:2])
    assert np.linalg.norm(offset) == pytest.approx(radius_before, abs=1e-4)
    assert offset[1] < -0.9 * radius_before


def test_speed_linear_then_stop_decelerates():
    backend = make_sim("empty")
    arm = backend.devices.arm
    arm.speed_linear((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), accel_m_s2=1.0)
    tick(backend, 0.5)
    assert arm.read().tcp_speed[0] == pytest.approx(0.1)
    arm.stop(decel_m_s2=1.0)
    tick(backend, 0.05)
    assert arm.read().tcp_speed[0] == pytest.approx(0.05, abs=0.002) and arm.read().moving
    tick(backend, 0.1)
    assert not arm.read().moving and arm.read().tcp_speed == (0.0,) * 6
    flange_matches_the_arm(backend)
    with pytest.raises(ValueError, match="6 finite numbers"):
        arm.speed_linear((0.1, 0.0), accel_m_s2=1.0)


def test_servo_pose_tracks_at_the_speed_limit():
    backend = make_sim("empty")
    arm = backend.devices.arm
    pose = arm.read().tcp_pose
    target = Pose((pose.position_m[0] + 0.02, *pose.position_m[1:]), pose.rotation_rad)
    arm.servo_pose(target)
    tick(backend, 0.01)
    assert arm.read().tcp_pose.position_m[0] == pytest.approx(pose.position_m[0] + 0.01)
    tick(backend, 0.02)
    assert arm.read().tcp_pose.position_m == pytest.approx(target.position_m)
    flange_matches_the_arm(backend)
