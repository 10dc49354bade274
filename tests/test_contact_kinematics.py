"""The contact-kinematics controller against hand-derived cases.

R is the roller radius at the contact (20 mm at mid-length), d the object's half-width at
the contacts. The expected values come from the rigid-body rolling relations written out
in each test, not from the module's own formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trrg_bt.hand_model.contact_kinematics import (
    FingerContact,
    FingerTargets,
    ObjectTwist,
    finger_commands,
    object_curvature_in_roller_frame,
    object_rotation_in_contact_frame,
    object_twist,
    roller_axis,
    surface_direction,
)
from trrg_bt.hand_model.limits import FINGERS, MAX_ROLLER_SPEED_RAD_S, PIVOT_LIMIT_RAD
from trrg_bt.hand_model.roller_geometry import RollerGeometry

R_M = 0.020  # mid-length roller radius
ROLLER = RollerGeometry()
ZERO_PIVOTS = {"A": 0.0, "B": 0.0}


def both(d_m: float, u_rad: float = 0.0) -> dict[str, FingerContact]:
    return {f: FingerContact(d_m, u_rad) for f in FINGERS}


def rollers(targets: dict[str, FingerTargets]) -> dict[str, float]:
    return {f: t.roller_velocity_rad_s for f, t in targets.items()}


def pivots(targets: dict[str, FingerTargets]) -> dict[str, float]:
    return {f: t.pivot_rad for f, t in targets.items()}


def assert_twist(actual: ObjectTwist, expected: ObjectTwist, abs_tol: float = 1e-9) -> None:
    assert actual.angular_rad_s == pytest.approx(expected.angular_rad_s, abs=abs_tol)
    assert actual.linear_m_s == pytest.approx(expected.linear_m_s, abs=abs_tol)


# --- conventions ---------------------------------------------------------------------
@pytest.mark.parametrize("theta", [0.0, 0.4, -1.1, math.pi / 2])
def test_surface_directions_are_tangent_and_normal_to_the_roller_axes(theta):
    for finger in FINGERS:
        a, t = roller_axis(finger, theta), surface_direction(finger, theta)
        assert a @ t == pytest.approx(0.0, abs=1e-12)
        assert a[0] == 0.0 and t[0] == 0.0  # both in the tangent plane (y, z)
        # w a x (contact - roller centre): the contact lies towards the mid-plane
        towards_mid = np.array([-1.0 if finger == "A" else 1.0, 0.0, 0.0])
        assert np.allclose(np.cross(a, towards_mid), t)
    assert np.allclose(surface_direction("A", 0.0), (0, 0, -1))
    assert np.allclose(surface_direction("B", 0.0), (0, 0, 1))


# --- Fig. 3 motions, inverse and forward -----------------------------------------------
@pytest.mark.parametrize("pen_radius_m", [0.004, 0.0055])
def test_pen_spin_needs_equal_roller_speeds_w_pen_r_over_R(pen_radius_m):
    """Pen spin about Y_O (Fig. 3D): w_pen = w_roller R / r, both rollers the same sign."""
    w_pen = 6.0
    targets = finger_commands(ObjectTwist.rotation("y", w_pen), both(pen_radius_m), ZERO_PIVOTS)
    for finger in FINGERS:
        assert targets[finger].pivot_rad == 0.0
        assert targets[finger].roller_velocity_rad_s == pytest.approx(w_pen * pen_radius_m / R_M)
        assert targets[finger].pivot_rate_rad_s == 0.0
        assert targets[finger].grip_velocity_m_s == 0.0
    forward = object_twist({"A": 2.0, "B": 2.0}, ZERO_PIVOTS, both(pen_radius_m))
    assert_twist(forward, ObjectTwist.rotation("y", 2.0 * R_M / pen_radius_m))


def test_opposite_roller_speeds_translate_along_z():
    """Fig. 3D's other case: opposite rolling pushes the object along Z_O at w R."""
    speed = 0.03
    targets = finger_commands(ObjectTwist.translation("z", speed), both(0.01), ZERO_PIVOTS)
    assert pivots(targets) == {"A": 0.0, "B": 0.0}
    assert targets["A"].roller_velocity_rad_s == pytest.approx(-speed / R_M)  # t_A = -z
    assert targets["B"].roller_velocity_rad_s == pytest.approx(+speed / R_M)
    forward = object_twist({"A": -1.0, "B": 1.0}, ZERO_PIVOTS, both(0.01))
    assert_twist(forward, ObjectTwist.translation("z", R_M))


def test_pivots_at_90_deg_slide_along_y():
    """Both pivots at 90 deg point t_A = t_B = +y: equal speeds slide the object along Y_O
    (Fig. 3C), at w R, whatever its size."""
    at_90 = {"A": PIVOT_LIMIT_RAD, "B": PIVOT_LIMIT_RAD}
    for d_m in (0.005, 0.03):
        forward = object_twist({"A": 1.5, "B": 1.5}, at_90, both(d_m))
        assert_twist(forward, ObjectTwist.translation("y", 1.5 * R_M))
    targets = finger_commands(ObjectTwist.translation("y", 0.02), both(0.01), at_90)
    for finger in FINGERS:
        assert targets[finger].pivot_rad == pytest.approx(PIVOT_LIMIT_RAD)
        assert targets[finger].roller_velocity_rad_s == pytest.approx(0.02 / R_M)


def test_rotation_about_z_turns_the_pivots_to_90_deg_with_opposite_surface_motion():
    """Fig. 3C: rotation about Z_O, contacts moving +-y at w_z d."""
    d_m, rate = 0.02, 1.0
    targets = finger_commands(ObjectTwist.rotation("z", rate), both(d_m), ZERO_PIVOTS)
    for finger, sense in (("A", 1.0), ("B", -1.0)):
        surface = targets[finger].roller_velocity_rad_s * R_M
        moved = surface * surface_direction(finger, targets[finger].pivot_rad)
        assert moved == pytest.approx((0.0, sense * rate * d_m, 0.0), abs=1e-12)
        assert abs(targets[finger].pivot_rad) == pytest.approx(PIVOT_LIMIT_RAD)


def test_rotation_about_x_is_opposite_pivot_rates_and_no_rolling():
    """Fig. 3B: A's pivot at +w_x and B's at -w_x; the rollers and pivots stay put."""
    current = {"A": 0.3, "B": -0.2}
    targets = finger_commands(ObjectTwist.rotation("x", 0.8), both(0.02), current)
    assert targets["A"].pivot_rate_rad_s == pytest.approx(0.8)
    assert targets["B"].pivot_rate_rad_s == pytest.approx(-0.8)
    for finger in FINGERS:
        assert targets[finger].roller_velocity_rad_s == 0.0
        assert targets[finger].pivot_rad == current[finger]  # no rolling: keep the pivot
    forward = object_twist(
        {"A": 0.0, "B": 0.0}, current, both(0.02), pivot_rates_rad_s={"A": 0.8, "B": -0.8}
    )
    assert_twist(forward, ObjectTwist.rotation("x", 0.8))


def test_translation_along_x_moves_both_base_joints_together():
    """Fig. 3E: A opens and B closes at v_x (grip positions: roller surface to mid-plane)."""
    targets = finger_commands(ObjectTwist.translation("x", 0.01), both(0.02), ZERO_PIVOTS)
    assert targets["A"].grip_velocity_m_s == pytest.approx(0.01)
    assert targets["B"].grip_velocity_m_s == pytest.approx(-0.01)
    assert rollers(targets) == {"A": 0.0, "B": 0.0}


@pytest.mark.parametrize("theta_deg", [10.0, 30.0, 60.0])
def test_crossed_rollers_screw_with_pitch_d_tan_theta(theta_deg):
    """Fig. 3F: both pivots at theta, both rollers at w: v_A = wR (0, s, -c), v_B =
    wR (0, s, c), so the centre moves at wR s along y and turns at wR c / d about y."""
    theta, d_m, w = math.radians(theta_deg), 0.025, 2.0
    forward = object_twist({"A": w, "B": w}, {"A": theta, "B": theta}, both(d_m))
    expected = ObjectTwist(
        (0.0, w * R_M * math.cos(theta) / d_m, 0.0), (0.0, w * R_M * math.sin(theta), 0.0)
    )
    assert_twist(forward, expected)
    assert forward.pitch_m_per_rad == pytest.approx(d_m * math.tan(theta))
    rate = 1.5
    screw = ObjectTwist.screw("y", rate, d_m * math.tan(theta))
    targets = finger_commands(screw, both(d_m), ZERO_PIVOTS)
    for finger in FINGERS:
        assert targets[finger].pivot_rad == pytest.approx(theta)
        assert targets[finger].roller_velocity_rad_s == pytest.approx(
            rate * d_m / (R_M * math.cos(theta))
        )


def test_screw_pitch_limits_zero_and_infinity():
    d_m = 0.025
    spin = finger_commands(ObjectTwist.screw("y", 2.0, 0.0), both(d_m), ZERO_PIVOTS)
    assert pivots(spin) == {"A": 0.0, "B": 0.0}  # pitch 0: the pen spin, parallel rollers
    assert spin["A"].roller_velocity_rad_s == pytest.approx(2.0 * d_m / R_M)
    assert spin["B"].roller_velocity_rad_s == pytest.approx(2.0 * d_m / R_M)
    slide_twist = ObjectTwist.screw("y", 0.0, math.inf, speed_m_s=0.02)
    assert_twist(slide_twist, ObjectTwist.translation("y", 0.02))
    slide = finger_commands(slide_twist, both(d_m), ZERO_PIVOTS)
    for finger in FINGERS:  # pitch inf: rollers along z, turned 90 deg
        assert slide[finger].pivot_rad == pytest.approx(PIVOT_LIMIT_RAD)
    # and the pitch grows monotonically from one limit to the other
    pitches = [
        object_twist({"A": 1.0, "B": 1.0}, {"A": th, "B": th}, both(d_m)).pitch_m_per_rad
        for th in np.linspace(0.0, math.radians(89.0), 12)
    ]
    assert pitches[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(pitches) > 0) and pitches[-1] > 50 * d_m
    at_90 = object_twist({"A": 1.0, "B": 1.0}, {"A": math.pi / 2, "B": math.pi / 2}, both(d_m))
    assert at_90.pitch_m_per_rad > 1e9  # cos(pi / 2) is 6e-17, not 0


def test_screw_constructor_and_pitch_of_a_twist():
    twist = ObjectTwist.screw("-z", 2.0, 0.01)
    assert twist.angular_rad_s == pytest.approx((0.0, 0.0, -2.0))
    assert twist.linear_m_s == pytest.approx((0.0, 0.0, -0.02))
    assert twist.pitch_m_per_rad == pytest.approx(0.01)
    assert ObjectTwist.screw((0.0, 3.0, 4.0), 1.0, -0.5).linear_m_s == pytest.approx(
        (0.0, -0.3, -0.4)
    )
    assert math.isnan(ObjectTwist().pitch_m_per_rad)
    combined = ObjectTwist.rotation("y", 1.0) + ObjectTwist.translation("y", 0.004)
    assert combined.pitch_m_per_rad == pytest.approx(0.004)


# --- round trip and pivot choice --------------------------------------------------------
def random_case(rng: np.random.Generator):
    contacts = {
        f: FingerContact(rng.uniform(0.004, 0.03), rng.uniform(-ROLLER.u_max, ROLLER.u_max))
        for f in FINGERS
    }
    twist = ObjectTwist(rng.uniform(-2.0, 2.0, 3), rng.uniform(-0.03, 0.03, 3))
    current = {f: rng.uniform(-PIVOT_LIMIT_RAD, PIVOT_LIMIT_RAD) for f in FINGERS}
    return twist, contacts, current


def test_forward_of_inverse_is_the_twist_for_random_feasible_twists():
    rng = np.random.default_rng(7)
    for _ in range(300):
        twist, contacts, current = random_case(rng)
        targets = finger_commands(twist, contacts, current)
        back = object_twist(
            rollers(targets),
            pivots(targets),
            contacts,
            pivot_rates_rad_s={f: t.pivot_rate_rad_s for f, t in targets.items()},
            grip_velocities_m_s={f: t.grip_velocity_m_s for f, t in targets.items()},
        )
        assert_twist(back, twist, abs_tol=1e-9)


def test_without_pivot_rates_and_grips_the_forward_map_sees_only_the_rolling():
    rng = np.random.default_rng(3)
    twist, contacts, current = random_case(rng)
    targets = finger_commands(twist, contacts, current)
    back = object_twist(rollers(targets), pivots(targets), contacts)
    assert back.angular_rad_s[0] == pytest.approx(0.0, abs=1e-12)
    assert back.linear_m_s[0] == pytest.approx(0.0, abs=1e-12)
    assert back.angular_rad_s[1:] == pytest.approx(twist.angular_rad_s[1:])
    assert back.linear_m_s[1:] == pytest.approx(twist.linear_m_s[1:])


def test_pivots_stay_in_range_and_pick_the_equivalent_nearest_the_current_one():
    rng = np.random.default_rng(11)
    for _ in range(300):
        twist, contacts, current = random_case(rng)
        targets = finger_commands(twist, contacts, current)
        for finger in FINGERS:
            chosen = targets[finger].pivot_rad
            assert abs(chosen) <= PIVOT_LIMIT_RAD
            # the other pivot rolling the same way is chosen +- pi, with the roller reversed
            for other in (chosen - math.pi, chosen + math.pi):
                if abs(other) <= PIVOT_LIMIT_RAD + 1e-12:
                    assert abs(chosen - current[finger]) <= abs(other - current[finger]) + 1e-12


def test_a_slide_along_y_flips_to_the_90_deg_side_nearest_the_current_pivot():
    """+90 deg with +w and -90 deg with -w move the contact the same way: keep near."""
    slide = ObjectTwist.translation("y", 0.02)
    near_plus = finger_commands(slide, both(0.01), {"A": 1.4, "B": 1.4})
    near_minus = finger_commands(slide, both(0.01), {"A": -1.4, "B": -1.4})
    for finger in FINGERS:
        assert near_plus[finger].pivot_rad == pytest.approx(PIVOT_LIMIT_RAD)
        assert near_minus[finger].pivot_rad == pytest.approx(-PIVOT_LIMIT_RAD)
        assert near_plus[finger].roller_velocity_rad_s == pytest.approx(1.0)
        assert near_minus[finger].roller_velocity_rad_s == pytest.approx(-1.0)


def test_a_direction_past_the_limit_is_reached_by_the_opposite_pivot_and_roller_sign():
    """Contact A moving along (0, sin 120 deg, -cos 120 deg): pivot 120 deg is out of range,
    so -60 deg with the roller reversed."""
    # object rotating about z and translating along z so that c_A = (0, a, b)
    direction = np.array([math.sin(math.radians(120)), -math.cos(math.radians(120))])
    d_m, speed = 0.01, 0.02
    # c_A = (v_y + w_z d, v_z): pick w_z and v_z; B does the mirror image
    twist = ObjectTwist((0.0, 0.0, speed * direction[0] / d_m), (0.0, 0.0, speed * direction[1]))
    targets = finger_commands(twist, both(d_m), ZERO_PIVOTS)
    assert targets["A"].pivot_rad == pytest.approx(math.radians(-60.0))
    assert targets["A"].roller_velocity_rad_s == pytest.approx(-speed / R_M)


def test_still_contacts_keep_their_pivot():
    current = {"A": 0.7, "B": -1.2}
    targets = finger_commands(ObjectTwist(), both(0.02), current)
    assert pivots(targets) == current
    assert rollers(targets) == {"A": 0.0, "B": 0.0}
    # a rotation about y turns the object about B's contact if d_B = 0: only A rolls
    targets = finger_commands(
        ObjectTwist.rotation("y", 1.0),
        {"A": FingerContact(0.02), "B": FingerContact(0.0)},
        current,
    )
    assert targets["B"].pivot_rad == -1.2 and targets["B"].roller_velocity_rad_s == 0.0
    assert targets["A"].pivot_rad == 0.0


def test_the_rolling_radius_follows_the_contact_latitude():
    u = 0.2
    targets = finger_commands(ObjectTwist.rotation("y", 2.0), both(0.01, u), ZERO_PIVOTS)
    radius = 0.100 * math.cos(u) - 0.080
    assert targets["A"].roller_velocity_rad_s == pytest.approx(2.0 * 0.01 / radius)


def test_the_gels_indentation_shortens_the_rolling_radius_both_ways():
    """A pen pressed 0.3 mm into the gel rolls on a 19.7 mm radius: the rollers turn
    20/19.7 faster for the same spin, and the same roller speed spins it that much slower."""
    pressed = {f: FingerContact(0.005, indentation_m=0.0003) for f in FINGERS}
    targets = finger_commands(ObjectTwist.rotation("y", 6.0), pressed, ZERO_PIVOTS)
    assert targets["A"].roller_velocity_rad_s == pytest.approx(6.0 * 0.005 / (R_M - 0.0003))
    forward = object_twist({"A": 2.0, "B": 2.0}, ZERO_PIVOTS, pressed)
    assert_twist(forward, ObjectTwist.rotation("y", 2.0 * (R_M - 0.0003) / 0.005))
    with pytest.raises(ValueError, match="deeper than the roller"):
        finger_commands(
            ObjectTwist.rotation("y", 6.0),
            {f: FingerContact(0.005, indentation_m=0.03) for f in FINGERS},
            ZERO_PIVOTS,
        )


# --- the paper's per-contact equation ---------------------------------------------------
SPHERICAL = RollerGeometry(r0_m=0.020, d0_m=0.0, length_m=0.030)


def test_sphere_on_a_spherical_roller_matches_two_rolling_spheres():
    """D0 = 0: the roller is a sphere of radius rho. Two spheres rolling on each other:
    the contact on the roller moves at rho r / (rho + r) (W x n), W the object's rotation
    relative to the roller, so in the contact frame (x along f_u, y along f_v)
    W_y = (1/rho + 1/r) rho du_f and W_x = -(1/rho + 1/r) rho cos(u) dv_f, where the
    contact's motion over the roller's material is dv_f = dv_s + w_r (v runs clockwise
    about the rolling axis, so the material moves at -w_r in v)."""
    rho, r = 0.020, 0.030
    u, du_s, dv_s, w_r = 0.2, 0.5, -1.0, 2.0
    dv_f = dv_s + w_r
    expected_relative = (
        -(1 / rho + 1 / r) * rho * math.cos(u) * dv_f,  # W_x
        (1 / rho + 1 / r) * rho * du_s,  # W_y
    )
    got = object_rotation_in_contact_frame(
        SPHERICAL, u, (du_s, dv_s), w_r, 1 / r, psi_rad=0.9, relative_to="roller"
    )
    assert got == pytest.approx(expected_relative)
    # numbers, for the record: (1/0.02 + 1/0.03) 0.02 = 5/3
    assert got == pytest.approx((-5 / 3 * math.cos(0.2) * 1.0, 5 / 3 * 0.5))
    hand = object_rotation_in_contact_frame(SPHERICAL, u, (du_s, dv_s), w_r, 1 / r, 0.9)
    # the roller itself turns at w_r about its axis: (cos u, 0) in the contact frame
    assert hand == pytest.approx((expected_relative[0] + w_r * math.cos(u), expected_relative[1]))


def test_pen_parallel_to_the_barrel_spins_at_w_r_rho_over_r():
    """Cylinder (pen, radius r) along the roller axis (psi = 0, K_obj = diag(0, 1/r) with
    x_obj its axis): with the contact still in the sensor, it turns relative to the hand
    at -w_r rho / r about the contact frame's x (the rolling axis), i.e. opposite the
    roller, 8 rad/s for w_r = 2, rho = 20 mm, r = 5 mm."""
    r = 0.005
    got = object_rotation_in_contact_frame(ROLLER, 0.0, (0.0, 0.0), 2.0, np.diag([0.0, 1 / r]))
    assert got == pytest.approx((-8.0, 0.0))
    # the contact moving along the roller at du_s tilts the pen about y: the pen is flat
    # that way, so the arc speed R0 du_s = W_y / (1/R0 + 0)
    got = object_rotation_in_contact_frame(ROLLER, 0.0, (0.3, 0.0), 0.0, np.diag([0.0, 1 / r]))
    assert got == pytest.approx((0.0, 0.3))


def test_cylinder_crossing_the_barrel_is_fed_along_its_axis_without_turning():
    """psi = 90 deg: the cylinder's axis along the contact frame's y (around the roller).
    K~_obj = diag(1/r, 0). Rolling alone feeds it along its axis: no rotation relative
    to the hand. The contact sliding along the roller at du_s rolls it about y at
    (1/R0 + 1/r) R0 du_s; the contact moving round the roller at dv_s turns it about x
    at -cos(u) dv_s relative to the hand."""
    r, u = 0.005, 0.15
    k_obj = np.diag([0.0, 1 / r])
    assert object_curvature_in_roller_frame(k_obj, math.pi / 2) == pytest.approx(
        np.diag([1 / r, 0.0])
    )
    fed = object_rotation_in_contact_frame(ROLLER, u, (0.0, 0.0), 3.0, k_obj, math.pi / 2)
    assert fed == pytest.approx((0.0, 0.0), abs=1e-12)
    rolled = object_rotation_in_contact_frame(ROLLER, u, (0.2, -0.4), 3.0, k_obj, math.pi / 2)
    assert rolled == pytest.approx((0.4 * math.cos(u), (1 / 0.1 + 1 / r) * 0.1 * 0.2))
    assert rolled[1] == pytest.approx(4.2)  # (10 + 200) x 0.1 x 0.2


def test_object_curvature_is_turned_by_psi():
    """R_psi K R_psi keeps K's eigenvalues; a cylinder's axis (zero curvature) lies along
    (cos psi, -sin psi) in the roller's contact frame."""
    r = 0.01
    for psi in (0.0, 0.3, 1.0, 2.5):
        k = object_curvature_in_roller_frame(np.diag([0.0, 1 / r]), psi)
        assert np.allclose(k, k.T)
        assert np.allclose(np.linalg.eigvalsh(k), [0.0, 1 / r])
        assert np.allclose(k @ [math.cos(psi), -math.sin(psi)], 0.0)
    assert object_curvature_in_roller_frame(1 / r, 0.7) == pytest.approx(np.eye(2) / r)


def _sphere_centre_to_contact(geometry: RollerGeometry, centre: np.ndarray, r: float):
    """(u, v) where a ball of radius r centred at `centre` (roller frame) touches the
    barrel: f + r n = (((R0 + r) cos u - D0) (cos v, -sin v), (R0 + r) sin u)."""
    u = math.asin(centre[2] / (geometry.r0_m + r))
    v = math.atan2(-centre[1], centre[0])
    return np.array([u, v])


def _contact_frame(geometry: RollerGeometry, u: float, v: float) -> np.ndarray:
    """Rows x (along f_u), y (along f_v), z (outward normal), in the roller frame."""
    x = np.array([-math.sin(u) * math.cos(v), math.sin(u) * math.sin(v), math.cos(u)])
    y = np.array([-math.sin(v), -math.cos(v), 0.0])
    z = geometry.normal(u, v)
    return np.array([x, y, z])


@pytest.mark.parametrize("u,v", [(0.0, 0.0), (0.2, -0.3), (-0.25, 0.6)])
def test_the_equation_matches_a_ball_rolled_over_the_barrel_numerically(u, v):
    """First principles, no contact equations: roll a ball (radius r) over the roller
    by a small rotation about the contact point, find the new contact from the ball's
    centre, and difference. The roller is still here, then turning at w_r (the picture
    seen by the stator then also turns at w_r about the rolling axis)."""
    r, dt = 0.015, 1e-6
    frame = _contact_frame(ROLLER, u, v)
    assert np.allclose(np.cross(frame[0], frame[1]), frame[2])  # right-handed
    contact = ROLLER.point(u, v)
    centre = contact + r * frame[2]
    for w_rel in ((1.3, 0.0), (0.0, -0.7), (0.4, 0.9)):
        omega = np.array([w_rel[0], w_rel[1], 0.25]) @ frame  # + a spin about the normal
        for w_r in (0.0, 2.5):
            spin = np.array([0.0, 0.0, w_r])

            def centre_at(t, omega=omega, spin=spin):
                moved = centre + t * np.cross(omega, centre - contact)  # rolling
                return moved + t * np.cross(spin, moved)  # and the roller's turn

            sensed_rate = (
                _sphere_centre_to_contact(ROLLER, centre_at(dt), r)
                - _sphere_centre_to_contact(ROLLER, centre_at(-dt), r)
            ) / (2 * dt)
            got = object_rotation_in_contact_frame(
                ROLLER, u, sensed_rate, w_r, 1 / r, relative_to="roller"
            )
            assert got == pytest.approx(w_rel, abs=1e-5)
            hand = object_rotation_in_contact_frame(ROLLER, u, sensed_rate, w_r, 1 / r)
            # relative to the hand: + the roller's spin, projected on x and y
            assert hand == pytest.approx(np.array(w_rel) + (frame @ spin)[:2], abs=1e-5)


def test_the_equation_agrees_with_the_two_finger_map_for_a_ball_between_the_rollers():
    """A ball between the rollers, random twists (no x motion): the ball's centre moves
    relative to each roller, so its contact moves in each sensor (u, v); the paper's
    equation then gives the twist's rotation components in the contact's tangent plane."""
    rng = np.random.default_rng(5)
    r, dt = 0.025, 1e-7
    contacts = both(r)
    for _ in range(40):
        twist = ObjectTwist((0.0, *rng.uniform(-2, 2, 2)), (0.0, *rng.uniform(-0.03, 0.03, 2)))
        current = {f: rng.uniform(-1.5, 1.5) for f in FINGERS}
        targets = finger_commands(twist, contacts, current)
        for finger in FINGERS:
            side = 1.0 if finger == "A" else -1.0
            th = targets[finger].pivot_rad
            # the stator frame in O: x to the mid-plane, y = t_i, z = a_i
            stator = np.array(
                [[-side, 0.0, 0.0], surface_direction(finger, th), roller_axis(finger, th)]
            )
            origin = np.array([side * (r + R_M), 0.0, 0.0])  # the roller's centre

            def sensed(t, stator=stator, origin=origin, linear=twist.linear):
                return _sphere_centre_to_contact(ROLLER, stator @ (t * linear - origin), r)

            rate = (sensed(dt) - sensed(-dt)) / (2 * dt)
            got = object_rotation_in_contact_frame(
                ROLLER, 0.0, rate, targets[finger].roller_velocity_rad_s, 1 / r
            )
            # contact frame at u = v = 0: x = the rolling axis, y = -t_i
            expected = (twist.angular @ stator[2], -(twist.angular @ stator[1]))
            assert got == pytest.approx(expected, abs=1e-5)


# --- bad input --------------------------------------------------------------------------
def test_too_fast_a_twist_says_which_finger_and_by_how_much():
    twist = ObjectTwist.rotation("y", 50.0)  # 50 x 0.005 / 0.02 = 12.5 rad/s
    with pytest.raises(
        ValueError, match=r"finger A's roller would need 12.5 rad/s, 2.5 rad/s over"
    ):
        finger_commands(twist, both(0.005), ZERO_PIVOTS)
    at_limit = ObjectTwist.rotation("y", MAX_ROLLER_SPEED_RAD_S * R_M / 0.005)
    finger_commands(at_limit, both(0.005), ZERO_PIVOTS)  # exactly at the limit is allowed
    with pytest.raises(ValueError, match="finger B"):
        finger_commands(
            ObjectTwist.rotation("y", 10.0),
            {"A": FingerContact(0.001), "B": FingerContact(0.03)},
            ZERO_PIVOTS,
        )


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: ObjectTwist((math.nan, 0, 0)), "angular_rad_s must be finite"),
        (lambda: ObjectTwist((0, 0, 0), (0, math.inf, 0)), "linear_m_s must be finite"),
        (lambda: ObjectTwist((0, 0)), "3 components"),
        (lambda: ObjectTwist.rotation("w", 1.0), "axis must be"),
        (lambda: ObjectTwist.rotation((0, 0, 0), 1.0), "zero vector"),
        (lambda: ObjectTwist.translation("x", math.nan), "speed_m_s must be finite"),
        (lambda: ObjectTwist.screw("y", 1.0, math.nan), "nan"),
        (lambda: ObjectTwist.screw("y", 1.0, math.inf), "give speed_m_s"),
        (lambda: ObjectTwist.screw("y", 1.0, 0.01, speed_m_s=0.1), "only for an infinite"),
        (lambda: FingerContact(math.nan), "d_m must be finite"),
        (lambda: FingerContact(-0.01), "distance"),
        (lambda: FingerContact(0.01, math.inf), "u_rad must be finite"),
        (lambda: FingerContact(0.01, indentation_m=-1e-4), "depth into the gel"),
        (lambda: FingerContact(0.01, indentation_m=math.nan), "indentation_m must be finite"),
    ],
)
def test_bad_values_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_bad_map_inputs_are_refused():
    twist = ObjectTwist.rotation("y", 1.0)
    with pytest.raises(ValueError, match="missing B"):
        finger_commands(twist, {"A": FingerContact(0.01)}, ZERO_PIVOTS)
    with pytest.raises(ValueError, match="unknown C"):
        finger_commands(twist, both(0.01), {"A": 0.0, "B": 0.0, "C": 0.0})
    with pytest.raises(ValueError, match="current_pivots_rad\\['A'\\] must be finite"):
        finger_commands(twist, both(0.01), {"A": math.nan, "B": 0.0})
    with pytest.raises(ValueError, match="off the roller"):
        finger_commands(twist, both(0.01, 0.5), ZERO_PIVOTS)
    with pytest.raises(ValueError, match="coincide"):
        finger_commands(twist, both(0.0), ZERO_PIVOTS)
    with pytest.raises(ValueError, match="ObjectTwist"):
        finger_commands((0, 1, 0), both(0.01), ZERO_PIVOTS)
    with pytest.raises(ValueError, match="roller_velocities_rad_s\\['B'\\] must be finite"):
        object_twist({"A": 1.0, "B": math.inf}, ZERO_PIVOTS, both(0.01))
    with pytest.raises(ValueError, match="pivot_rates_rad_s needs"):
        object_twist({"A": 1.0, "B": 1.0}, ZERO_PIVOTS, both(0.01), pivot_rates_rad_s={"A": 0})
    with pytest.raises(ValueError, match="u_dot_sensed_rad_s"):
        object_rotation_in_contact_frame(ROLLER, 0.0, (0.0, math.nan), 1.0, 10.0)
    with pytest.raises(ValueError, match="off the roller"):
        object_rotation_in_contact_frame(ROLLER, 1.0, (0.0, 0.0), 1.0, 10.0)
    with pytest.raises(ValueError, match="object_curvature_1_m"):
        object_rotation_in_contact_frame(ROLLER, 0.0, (0.0, 0.0), 1.0, np.ones(3))
    with pytest.raises(ValueError, match="relative_to"):
        object_rotation_in_contact_frame(ROLLER, 0.0, (0.0, 0.0), 1.0, 10.0, relative_to="x")
