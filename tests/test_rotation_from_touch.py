"""The object's rotation inferred from the felt contacts' motion (the paper's equation,
after Montana) in frame O, and `hold_contact_centred`'s rate loop that closes on it
(`rotation_from: touch`); `screw_along_path`'s parameters and twist."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trrg_bt.hand_model.contact_kinematics import (
    FingerContact,
    ObjectTwist,
    RollerContactKinematics,
    finger_commands,
    object_rotation_from_touch,
    object_twist,
    roller_axis,
    surface_direction,
)
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.plugins.screwing import ScrewAlongPath, plane_screw_twist
from trrg_bt.testing import run_yaml
from trrg_bt.tree.params import ParamValueError

ROLLER = RollerGeometry()
R_M = ROLLER.radius_at(0.0)


def _ball_contact_uv(centre: np.ndarray, r: float) -> np.ndarray:
    """(u, v) where a ball of radius r centred at `centre` (the roller's frame: x to the
    mid-plane, y = t_i, z = a_i) touches the barrel."""
    u = math.asin(centre[2] / (ROLLER.r0_m + r))
    v = math.atan2(-centre[1], centre[0])
    return np.array([u, v])


def test_a_ball_rolled_between_the_rollers_is_felt_turning_as_it_turns():
    """Random twists of a ball (no motion along the grasp axis): each finger's felt contact
    motion gives the ball's rotation in frame O, less the spin about the grasp axis."""
    rng = np.random.default_rng(11)
    r, dt = 0.025, 1e-7
    contacts = {f: FingerContact(r) for f in FINGERS}
    for _ in range(30):
        twist = ObjectTwist((0.0, *rng.uniform(-2, 2, 2)), (0.0, *rng.uniform(-0.03, 0.03, 2)))
        current = {f: rng.uniform(-1.5, 1.5) for f in FINGERS}
        targets = finger_commands(twist, contacts, current)
        for finger in FINGERS:
            side = 1.0 if finger == "A" else -1.0
            th = targets[finger].pivot_rad
            stator = np.array(
                [[-side, 0.0, 0.0], surface_direction(finger, th), roller_axis(finger, th)]
            )
            origin = np.array([side * (r + R_M), 0.0, 0.0])

            def felt(t, stator=stator, origin=origin, linear=twist.linear):
                return _ball_contact_uv(stator @ (t * linear - origin), r)

            rate = (felt(dt) - felt(-dt)) / (2 * dt)
            got = object_rotation_from_touch(
                finger, th, felt(0.0), rate, targets[finger].roller_velocity_rad_s, 1 / r
            )
            assert got == pytest.approx((0.0, *twist.angular[1:]), abs=1e-5)


def test_a_disc_turning_with_its_contacts_still_is_felt_as_the_rigid_map_has_it():
    """A round rim, contacts mid-patch and still: the touch inference is the no-slip map."""
    d_m = 0.04
    kinematics = RollerContactKinematics()
    contacts = {f: FingerContact(d_m) for f in FINGERS}
    targets = finger_commands(ObjectTwist.rotation("y", 3.0), contacts, dict.fromkeys(FINGERS, 0.0))
    rollers = {f: t.roller_velocity_rad_s for f, t in targets.items()}
    rigid = object_twist(rollers, dict.fromkeys(FINGERS, 0.0), contacts)
    for finger in FINGERS:
        felt = kinematics.object_rotation(
            finger, 0.0, (0.0, 0.0), (0.0, 0.0), rollers[finger], np.diag([0.0, 1 / d_m])
        )
        assert felt == pytest.approx(rigid.angular, abs=1e-9)
        assert felt[1] == pytest.approx(3.0)


def test_a_contact_sliding_round_the_roller_changes_the_felt_rate():
    """The same rollers, the contact moving round the roller (a non-round rim): felt
    differently from the rigid map, which cannot see it."""
    d_m = 0.04
    still = object_rotation_from_touch("A", 0.0, (0.0, 0.0), (0.0, 0.0), -6.0, 1 / d_m)
    moving = object_rotation_from_touch("A", 0.0, (0.0, 0.1), (0.0, 0.5), -6.0, 1 / d_m)
    assert abs(moving[1] - still[1]) > 0.3


def test_bad_felt_coordinates_are_refused():
    with pytest.raises(ValueError, match="contact_uv_rad"):
        object_rotation_from_touch("A", 0.0, (math.nan, 0.0), (0.0, 0.0), 1.0, 10.0)
    with pytest.raises(ValueError, match="no finger"):
        object_rotation_from_touch("C", 0.0, (0.0, 0.0), (0.0, 0.0), 1.0, 10.0)


SPIN = """
    version: 1
    main: t
    trees:
      t:
        sequence:
          children:
            - grasp: {force_n: 5.0, timeout_s: 2.0}
            - hold_contact_centred:
                name: spin
                rotation_rad_s: [0.0, 4.0, 0.0]
                centre: around
                rotation_from: ROTATION_FROM
                duration_s: 2.0
"""


class SpinNode:
    """Keeps the `spin` node's behaviour, to look at after the run."""

    behaviour = None

    def on_start(self, run) -> None:
        self.behaviour = next(n.behaviour for n in run.tree.nodes if n.behaviour.name == "spin")

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, result) -> None:
        pass


@pytest.mark.parametrize("rotation_from", ["rigid", "touch"])
def test_the_rate_loop_keeps_the_rollers_where_touch_agrees_with_the_command(
    mock_backend, rotation_from
):
    """On the mock, whose felt contact stays put as the pen turns, the felt rotation is the
    commanded one, so the loop leaves the rollers alone (a wrong sign anywhere would drive
    them to a limit of its range); rigid never trims them."""
    watch = SpinNode()
    text = SPIN.replace("ROTATION_FROM", rotation_from)
    run = run_yaml(text, mock_backend("pen"), observers=[watch])
    assert run.result.outcome == "success", run.result.message
    spin = watch.behaviour
    if rotation_from == "rigid":
        assert spin.felt_rotation_rad_s is None and spin.rate_scale == 1.0
    else:
        assert spin.felt_rotation_rad_s[1] == pytest.approx(4.0, rel=0.1)
        assert spin.rate_scale == pytest.approx(1.0, abs=0.1)


def test_a_plane_screw_turns_about_the_way_of_travel_by_the_pitch():
    twist = plane_screw_twist(np.array([0.003, 0.004]), np.array([0.003, 0.004]), 0.01)
    assert twist.linear_m_s == pytest.approx((0.0, 0.003, 0.004))
    assert twist.angular_rad_s == pytest.approx((0.0, 0.3, 0.4))
    assert twist.pitch_m_per_rad == pytest.approx(0.01)
    slide = plane_screw_twist(np.array([0.0, 0.004]), np.array([0.0, 0.004]), math.inf)
    assert slide.angular_rad_s == (0.0, 0.0, 0.0)
    # a correction off the path translates only
    corrected = plane_screw_twist(np.array([0.001, 0.004]), np.array([0.0, 0.004]), 0.01)
    assert corrected.angular_rad_s == pytest.approx((0.0, 0.0, 0.4))


@pytest.mark.parametrize(
    "waypoints, pitch, message",
    [
        ((), 0.01, "at least one point"),
        (((0.01,),), 0.01, r"\[y, z\]"),
        (((0.01, math.nan),), 0.01, r"\[y, z\]"),
        (((0.01, 0.0),), 0.0, "turns without advancing"),
    ],
)
def test_screw_along_path_refuses_paths_it_cannot_follow(waypoints, pitch, message):
    with pytest.raises(ParamValueError, match=message):
        ScrewAlongPath.Params(waypoints_m=waypoints, pitch_m_per_rad=pitch)
