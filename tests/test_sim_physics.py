"""The simulator's physics against the rolling kinematics: pen, card, sphere, joint limits.

Angles are integrated tick by tick from relative rotations, so turns of any size count.
R is the roller radius at the contact (20 mm: the barrel's mid-length, where a flat card,
a parallel pen and a centred sphere touch it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trrg_bt.drivers.sim.config import HandParams
from trrg_bt.drivers.sim.harness import grasp, grasp_and_lift, make_sim, move_by
from trrg_bt.drivers.sim.scenes import DECK_APPROACH_M
from trrg_bt.hal.hand import FingerCommand, HandCommand
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hand_model.limits import FINGERS, PIVOT_LIMIT_RAD
from trrg_bt.hand_model.rotations import rotation_vector

R_ROLLER_M = 0.020


class SpinMeter:
    """Accumulates a body's rotation (world frame) from tick to tick."""

    def __init__(self, backend, body: str):
        self.body = body
        self.rotation = backend.ground_truth().objects[body].rotation
        self.world_rad = np.zeros(3)
        self.local_rad = np.zeros(3)

    def __call__(self, backend) -> None:
        rotation = backend.ground_truth().objects[self.body].rotation
        self.world_rad += rotation_vector(rotation @ self.rotation.T)
        self.local_rad += rotation_vector(self.rotation.T @ rotation)
        self.rotation = rotation


def true_roller_rad(backend, finger: str) -> float:
    return backend.ground_truth().fingers[finger].roller_angle_rad


def material_point_travel_m(before, after, point_m) -> np.ndarray:
    """How far the material point of a body that was at `point_m` has moved."""
    local = before.rotation.T @ (np.asarray(point_m) - np.asarray(before.position_m))
    return np.asarray(after.position_m) + after.rotation @ local - np.asarray(point_m)


# --- rolling ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pen_spins_at_roller_speed_times_radius_ratio(seed):
    """Both rollers at +2 rad/s: their facing surfaces move in opposite senses along tool z
    (the HAL convention), so the pen spins about its axis at w_pen = w_roller R / r."""
    backend = make_sim("pen", seed, ideal_hand=True)
    radius_m = backend.config.objects[0].radius_m
    grasp_and_lift(backend, force_n=5.0)
    hand = backend.devices.hand
    for finger in FINGERS:
        hand.finger(finger).command_roller_velocity(2.0)
    tick(backend, 0.2)  # past the start-up
    start = {f: true_roller_rad(backend, f) for f in FINGERS}
    meter = SpinMeter(backend, "pen")
    tick(backend, 0.5, each=meter)
    rolled_rad = np.mean([true_roller_rad(backend, f) - start[f] for f in FINGERS])
    assert rolled_rad == pytest.approx(1.0, rel=0.02)  # 2 rad/s for 0.5 s
    spin_rad = abs(meter.local_rad[2])  # the capsule's axis is its local z
    assert spin_rad == pytest.approx(rolled_rad * R_ROLLER_M / radius_m, rel=0.02)
    assert backend.ground_truth().objects["pen"].position_m[2] > 0.23  # still held, lifted


def test_rollers_pivoted_90_deg_slide_the_pen_along_its_axis():
    """Both pivots at 90 deg turn the roller axes along tool z: equal roller speeds now move
    both contact surfaces along the pen's axis, which slides by (roller angle) x R."""
    backend = make_sim("pen", 1, ideal_hand=True)
    grasp_and_lift(backend, force_n=5.0)
    hand = backend.devices.hand
    for finger in FINGERS:
        hand.finger(finger).command_pivot(PIVOT_LIMIT_RAD)
    tick(backend, 0.6)
    for finger in FINGERS:
        hand.finger(finger).command_roller_velocity(2.0)
    tick(backend, 0.1)
    before = backend.ground_truth()
    tick(backend, 0.3)
    after = backend.ground_truth()
    rolled_rad = np.mean(
        [after.fingers[f].roller_angle_rad - before.fingers[f].roller_angle_rad for f in FINGERS]
    )
    slide = np.subtract(after.objects["pen"].position_m, before.objects["pen"].position_m)
    assert abs(slide[1]) == pytest.approx(rolled_rad * R_ROLLER_M, rel=0.02)  # along world y
    assert abs(slide[0]) < 0.1 * abs(slide[1]) and abs(slide[2]) < 0.1 * abs(slide[1])


def pinch_deck_edge(backend, force_n: float = 4.0) -> None:
    """Reach in until the cards' edge is between the rollers, then pinch it."""
    move_by(backend, (DECK_APPROACH_M, 0.0, 0.0), speed_m_s=0.05)
    grasp(backend, force_n, settle_s=0.4)


@pytest.mark.parametrize("seed", [0, 1])
def test_bottom_card_moves_by_roller_angle_times_radius(seed):
    """Roller A under the pinched deck edge pulls the bottom card out by (roller angle) x R."""
    backend = make_sim("card_deck", seed, ideal_hand=True)
    pinch_deck_edge(backend)
    truth = backend.ground_truth()
    bottom = f"card_{len(truth.objects) - 1}"
    assert 2.0 < truth.fingers["A"].contact_normal_force_n < 6.0
    assert 2.0 < truth.fingers["B"].contact_normal_force_n < 6.0
    backend.devices.hand.A.command_roller_velocity(1.0)
    tick(backend, 0.1)
    before = backend.ground_truth()
    contact_m = before.contacts_between("A_roller", bottom)[0].position_m
    tick(backend, 0.4)
    after = backend.ground_truth()
    rolled_rad = after.fingers["A"].roller_angle_rad - before.fingers["A"].roller_angle_rad
    travel = material_point_travel_m(before.objects[bottom], after.objects[bottom], contact_m)
    assert travel[0] < 0  # out of the deck, towards the hand (-x)
    assert np.linalg.norm(travel[:2]) == pytest.approx(rolled_rad * R_ROLLER_M, rel=0.02)
    motor_rad = after.fingers["A"].motor_angle_rad - before.fingers["A"].motor_angle_rad
    assert np.linalg.norm(travel[:2]) == pytest.approx(motor_rad * R_ROLLER_M, rel=0.02)
    top = after.objects["card_0"].position_m[0] - before.objects["card_0"].position_m[0]
    assert abs(top) < 0.05 * np.linalg.norm(travel[:2])  # B holds the top card


@pytest.mark.parametrize("pivot_deg", [15.0, 30.0])
def test_crossed_rollers_screw_the_sphere_with_pitch_r_tan_pivot(pivot_deg):
    """Screw pitch of a sphere between crossed rollers: r_s tan(theta) per radian.

    Both pivots at theta turn the roller axes to (0, -cos, -sin) and (0, -cos, +sin) in
    the tool frame: crossed by 2 theta. With both rollers at w, the contact surfaces move
    at v_A = wR (0, s, -c) and v_B = wR (0, s, +c) (s = sin theta, c = cos theta). No slip
    at the contacts (+-r_s along x) gives the centre v = (v_A + v_B) / 2 = wR s along y and
    W x (r_s x) = (v_A - v_B) / 2, so W = wR c / r_s about y (torsional friction keeps the
    spin about x at zero). Translation along, and rotation about, the same axis y: a screw
    with pitch |v| / |W| = r_s tan(theta) (zero at theta = 0, infinite at 90 deg).
    """
    backend = make_sim("sphere", 0, ideal_hand=True)
    radius_m = backend.config.objects[0].radius_m
    grasp_and_lift(backend, force_n=5.0)
    hand = backend.devices.hand
    for finger in FINGERS:
        hand.finger(finger).command_pivot(math.radians(pivot_deg))
    tick(backend, 0.3)
    for finger in FINGERS:
        hand.finger(finger).command_roller_velocity(2.0)
    tick(backend, 0.1)
    before = backend.ground_truth()
    meter = SpinMeter(backend, "sphere")
    tick(backend, 0.4, each=meter)
    after = backend.ground_truth()
    travel = np.subtract(after.objects["sphere"].position_m, before.objects["sphere"].position_m)
    turned_rad = meter.world_rad[1]  # tool y is world -y: the axis is the same line
    assert abs(travel[1]) > 0.003 and abs(turned_rad) > 0.2
    assert travel[1] / turned_rad == pytest.approx(
        radius_m * math.tan(math.radians(pivot_deg)), rel=0.03
    )


# --- joints ------------------------------------------------------------------------------
def test_grip_force_never_exceeds_the_commanded_limit_at_any_physics_step():
    """The base servo's force (what the HAL reads) stays within the current limit, step by
    step, as the limit is raised and lowered; at rest the contact force equals it."""
    backend = make_sim("pen", 0, ideal_hand=True)
    hand = backend.devices.hand
    hand.read()
    peaks = []
    for limit_n, duration_s in ((8.0, 0.6), (2.0, 0.3), (12.0, 0.3), (0.5, 0.3)):
        for finger in FINGERS:
            hand.finger(finger).command_grip(0.0, limit_n)
        measured = []

        def sample(b, measured=measured):
            state = b.devices.hand.read_state()
            measured.append(max(state.fingers[f].grip_force_n for f in FINGERS))

        tick(backend, duration_s, dt_s=backend.model.opt.timestep, each=sample)
        assert max(measured) <= limit_n + 1e-9
        peaks.append(max(measured))
        truth = backend.ground_truth()
        for finger in FINGERS:
            contact_n = truth.fingers[finger].contact_normal_force_n
            assert contact_n == pytest.approx(limit_n, rel=0.02, abs=0.06)  # + the pen's posts
            assert truth.fingers[finger].grip_force_limit_n == limit_n
    assert peaks == pytest.approx([8.0, 2.0, 12.0, 0.5])  # and it does reach each limit


def test_a_finger_moving_freely_reads_no_contact_force():
    """The base profile accelerates gently, so free motion stays under the grasp node's
    0.5 N touch threshold: only an object makes the force reading rise."""
    backend = make_sim("empty", ideal_hand=True)
    hand = backend.devices.hand
    hand.read()
    for finger in FINGERS:
        hand.finger(finger).command_grip(0.01, 10.0)
    readings = []

    def sample(b):
        state = b.devices.hand.read_state().fingers["A"]
        readings.append((state.grip_position_m, abs(state.grip_force_n)))

    tick(backend, 1.0, each=sample)
    assert readings[-1][0] == pytest.approx(0.01, abs=1e-4)  # it arrived
    assert max(force for _, force in readings) < 0.5


def test_force_limit_rises_at_the_ramp_rate_and_is_clamped_to_the_hardware_maximum():
    backend = make_sim("pen", 0, ideal_hand=True)
    hand = backend.devices.hand
    hand.read()
    over = FingerCommand(grip_position_m=0.0, grip_force_limit_n=500.0)
    hand.write_command(HandCommand({f: over for f in FINGERS}))  # bypasses Finger checks
    ramp_n_s = backend.config.hand.grip_force_ramp_n_s
    backend.step(0.05)
    limit_n = backend.ground_truth().fingers["A"].grip_force_limit_n
    assert limit_n == pytest.approx(10.0 + ramp_n_s * 0.05, abs=ramp_n_s * 0.0011)
    backend.step(0.5)
    truth = backend.ground_truth()
    assert truth.fingers["A"].grip_force_limit_n == 68.3
    assert truth.fingers["A"].contact_normal_force_n == pytest.approx(68.3, rel=0.02)


def test_pivot_range_is_enforced():
    backend = make_sim("empty", ideal_hand=True)
    hand = backend.devices.hand
    state = hand.read()
    with pytest.raises(ValueError, match="pivot"):
        hand.A.command_pivot(3.0)  # the HAL refuses; a raw command is clamped instead
    command = HandCommand(
        {
            "A": FingerCommand(state.fingers["A"].grip_position_m, pivot_rad=3.0),
            "B": FingerCommand(state.fingers["B"].grip_position_m, pivot_rad=-3.0),
        }
    )
    hand.pending = command  # what tick() writes
    tick(backend, 0.1)
    speed_rad_s = backend.config.hand.pivot_speed_rad_s
    assert hand.read().fingers["A"].pivot_rad == pytest.approx(0.1 * speed_rad_s, abs=0.03)
    angles = []
    tick(backend, 1.0, each=lambda b: angles.append(b.ground_truth().fingers["A"].pivot_rad))
    fingers = hand.read().fingers
    assert fingers["A"].pivot_rad == pytest.approx(PIVOT_LIMIT_RAD, abs=0.005)
    assert fingers["B"].pivot_rad == pytest.approx(-PIVOT_LIMIT_RAD, abs=0.005)
    assert max(angles) <= PIVOT_LIMIT_RAD + 0.005


def test_roller_position_mode_walks_to_the_angle_at_the_speed_limit():
    backend = make_sim("empty", ideal_hand=True)
    hand = backend.devices.hand
    hand.read()
    hand.A.command_roller_angle(1.0)  # position mode, at most 10 rad/s
    tick(backend, 0.05)
    hand_params = backend.config.hand
    lag_rad = 10.0 * hand_params.roller_damping_n_m_s_rad / hand_params.roller_stiffness_n_m_rad
    assert hand.read().fingers["A"].roller_angle_rad == pytest.approx(0.5 - lag_rad, abs=0.005)
    tick(backend, 0.2)
    assert hand.read().fingers["A"].roller_angle_rad == pytest.approx(1.0, abs=1e-3)
    assert backend.drives.steady  # arrived: the drive's inputs hold


def test_zero_roller_command_holds_against_the_other_roller():
    """Non-backdrivable: A at zero command holds its angle while B rolls the pen."""
    backend = make_sim("pen", 0, ideal_hand=True)
    grasp_and_lift(backend, force_n=5.0)
    hand = backend.devices.hand
    start = backend.ground_truth().fingers["A"]
    hand.B.command_roller_velocity(3.0)
    tick(backend, 0.5)
    held = backend.ground_truth().fingers["A"]
    assert abs(held.motor_angle_rad - start.motor_angle_rad) < 0.01
    backlash_rad = backend.config.hand.backlash_rad
    assert abs(held.roller_angle_rad - start.roller_angle_rad) <= backlash_rad + 0.01


def test_backlash_separates_the_true_roller_angle_from_the_motor_angle():
    """Driving a load (the pinched bottom card), the roller trails the motor by half the dead band, on
    whichever side the motor pulls it."""
    backend = make_sim("card_deck", 0, ideal_hand=True)
    pinch_deck_edge(backend)
    hand = backend.devices.hand
    half_rad = backend.config.hand.backlash_rad / 2
    offsets = []
    for speed in (2.0, -2.0):
        hand.A.command_roller_velocity(speed)
        tick(backend, 0.2)
        offsets.append(backend.ground_truth().fingers["A"].backlash_rad)
    assert offsets[0] == pytest.approx(-half_rad, abs=0.2 * half_rad)
    assert offsets[1] == pytest.approx(half_rad, abs=0.2 * half_rad)
    # and the roller history looks back through the camera latency
    now_s = backend.clock.now_s()
    latency_s = backend.config.cameras.latency_s
    true_then, motor_then = backend.roller_angles_at("A", now_s - latency_s)
    truth = backend.ground_truth().fingers["A"]
    assert truth.roller_angle_rad - true_then == pytest.approx(-2.0 * latency_s, rel=0.05)
    assert true_then - motor_then == pytest.approx(half_rad, abs=0.2 * half_rad)


def test_a_held_pen_follows_the_arm_without_slipping():
    backend = make_sim("pen", 0, ideal_hand=True)
    grasp_and_lift(backend, force_n=5.0)
    before = backend.ground_truth()
    move_by(backend, (0.03, -0.02, 0.03), speed_m_s=0.2)
    after = backend.ground_truth()
    moved_tcp = np.subtract(after.tcp_pose.position_m, before.tcp_pose.position_m)
    moved_pen = np.subtract(after.objects["pen"].position_m, before.objects["pen"].position_m)
    assert moved_pen == pytest.approx(moved_tcp, abs=0.0005)


# --- determinism ---------------------------------------------------------------------------
def _trajectory(seed: int) -> np.ndarray:
    backend = make_sim("pen", seed, ideal_hand=True)
    grasp(backend, force_n=4.0, settle_s=0.3)
    hand = backend.devices.hand
    for finger in FINGERS:
        hand.finger(finger).command_roller_velocity(1.5)
    samples = []
    tick(backend, 0.3, each=lambda b: samples.append(b.data.qpos.copy()))
    return np.array(samples)


def test_same_seed_same_trajectory_different_seed_different_trajectory():
    first, again, other = _trajectory(3), _trajectory(3), _trajectory(4)
    assert np.array_equal(first, again)
    assert first.shape == other.shape and not np.allclose(first, other)


def test_a_pivot_sits_its_zero_error_away_from_where_its_encoder_says():
    """Commands and readings are in the encoder's frame; the true angle is off by the error."""
    zero_error_rad = (math.radians(2.0), math.radians(-1.0))
    hand_params = dataclasses.replace(HandParams(), pivot_zero_error_rad=zero_error_rad)
    backend = make_sim("empty", 0, hand=hand_params)
    hand = backend.devices.hand
    hand.read()
    for finger in FINGERS:
        hand.finger(finger).command_pivot(0.2)
    tick(backend, 1.0)
    read, true = hand.read().fingers, backend.ground_truth().fingers
    for finger, error_rad in zip(FINGERS, zero_error_rad, strict=True):
        assert read[finger].pivot_rad == pytest.approx(0.2, abs=0.003)
        assert true[finger].pivot_rad == pytest.approx(0.2 + error_rad, abs=0.003)
    with pytest.raises(ValueError, match="pivot_zero_error_rad"):
        HandParams(pivot_zero_error_rad=(math.radians(12.0), 0.0))
