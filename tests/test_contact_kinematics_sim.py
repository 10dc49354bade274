"""The contact-kinematics controller's targets, commanded in the simulator.

The inverse map's pivots and roller velocities go to the HAL unchanged; ground truth
(the object's pose, integrated tick by tick as tests/test_sim_physics.py's SpinMeter
does) is turned into the tool frame O, where the twist was asked for.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from trrg_bt.drivers.sim.harness import grasp_and_lift, make_sim
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hand_model.contact_kinematics import FingerContact, ObjectTwist, finger_commands
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_matrix, rotation_vector


class ToolFrameMeter:
    """A body's rotation (rad, summed tick by tick) and travel (m), in the tool frame."""

    def __init__(self, backend, body: str):
        self.body = body
        truth = backend.ground_truth()
        self.tool = rotation_matrix(truth.tcp_pose.rotation_rad)  # tool -> world
        self.start_m = np.asarray(truth.objects[body].position_m)
        self.rotation = truth.objects[body].rotation
        self.turned_rad = np.zeros(3)

    def __call__(self, backend) -> None:
        rotation = backend.ground_truth().objects[self.body].rotation
        self.turned_rad += self.tool.T @ rotation_vector(rotation @ self.rotation.T)
        self.rotation = rotation

    def travel_m(self, backend) -> np.ndarray:
        now = np.asarray(backend.ground_truth().objects[self.body].position_m)
        return self.tool.T @ (now - self.start_m)


def command(backend, twist: ObjectTwist, radius_m: float):
    """Send the inverse map's pivots and roller velocities; return the targets."""
    hand = backend.devices.hand
    state = hand.read()
    current = {f: state.fingers[f].pivot_rad for f in FINGERS}
    contacts = {f: FingerContact(radius_m, 0.0) for f in FINGERS}  # centred: mid-length
    targets = finger_commands(twist, contacts, current)
    for finger in FINGERS:
        hand.finger(finger).command_pivot(targets[finger].pivot_rad)
    return targets


def roll(backend, targets) -> None:
    for finger in FINGERS:
        backend.devices.hand.finger(finger).command_roller_velocity(
            targets[finger].roller_velocity_rad_s
        )


@pytest.mark.parametrize("seed", [0, 2])
def test_pen_spins_at_the_commanded_rate(seed):
    backend = make_sim("pen", seed, ideal_hand=True)
    radius_m = backend.config.objects[0].radius_m
    grasp_and_lift(backend, force_n=5.0)
    rate_rad_s = 7.0
    targets = command(backend, ObjectTwist.rotation("y", rate_rad_s), radius_m)
    assert all(t.pivot_rad == 0.0 for t in targets.values())
    roll(backend, targets)
    tick(backend, 0.2)  # past the start-up
    meter = ToolFrameMeter(backend, "pen")
    duration_s = 0.5
    tick(backend, duration_s, each=meter)
    spin = meter.turned_rad / duration_s
    assert spin[1] == pytest.approx(rate_rad_s, rel=0.03)
    assert np.hypot(spin[0], spin[2]) < 0.03 * rate_rad_s
    assert np.linalg.norm(meter.travel_m(backend)) < 0.001  # spinning in place


SCREW_RATE_RAD_S = 2.0
SCREW_DURATION_S = 0.3


@functools.cache
def screw_run(pitch_m_per_rad: float):
    """Ball between the rollers crossed by the inverse map for a screw about y: the
    targets, and the ball's rotation and travel (tool frame) over SCREW_DURATION_S."""
    backend = make_sim("sphere", 0, ideal_hand=True)
    radius_m = backend.config.objects[0].radius_m
    grasp_and_lift(backend, force_n=5.0)
    twist = ObjectTwist.screw("y", SCREW_RATE_RAD_S, pitch_m_per_rad)
    targets = command(backend, twist, radius_m)
    tick(backend, 0.3)  # the pivots turn to the crossed position
    roll(backend, targets)
    tick(backend, 0.1)
    meter = ToolFrameMeter(backend, "sphere")
    tick(backend, SCREW_DURATION_S, each=meter)
    return radius_m, targets, meter.turned_rad, meter.travel_m(backend)


@pytest.mark.parametrize("pitch_m_per_rad", [0.006, 0.012])
def test_sphere_screws_with_the_commanded_pitch_and_rate(pitch_m_per_rad):
    radius_m, targets, turned, travel = screw_run(pitch_m_per_rad)
    for finger in FINGERS:  # crossed by the same angle: the paper's screw configuration
        assert targets[finger].pivot_rad == pytest.approx(np.arctan(pitch_m_per_rad / radius_m))
    assert turned[1] / SCREW_DURATION_S == pytest.approx(SCREW_RATE_RAD_S, rel=0.03)
    assert travel[1] / turned[1] == pytest.approx(pitch_m_per_rad, rel=0.03)
    assert abs(turned[2]) < 0.03 * abs(turned[1])
    assert np.hypot(travel[0], travel[2]) < 0.03 * abs(travel[1])  # along y only


@pytest.mark.xfail(
    strict=True,
    reason="the simulator spins the ball about the grasp axis at 9-11 % of the screw rate "
    "(superlinear in the rate; ~2 % with noslip_iterations = 0), where the kinematics "
    "(torsional friction, pivots still) says zero",
)
def test_sphere_screw_does_not_spin_about_the_grasp_axis():
    _, _, turned, _ = screw_run(0.012)
    assert abs(turned[0]) < 0.03 * abs(turned[1])
