"""The hand's transmissions against cases worked by hand from the paper's numbers."""

from __future__ import annotations

import math

import pytest

from trrg_bt.hand_model.limits import GRIP_PAST_MIDPLANE_M
from trrg_bt.hand_model.linkages import BaseLinkage, PivotLinkage, RollerGearTrain

BASE = BaseLinkage()  # a 60 mm input link, closed at the mid-plane


def test_the_roller_translates_on_the_links_circle():
    assert BASE.position_m(0.0) == 0.0
    assert BASE.position_m(math.radians(30)) == pytest.approx(0.030)  # 60 mm x sin 30 deg
    assert BASE.max_position_m == pytest.approx(0.060)
    assert BASE.link_angle_rad(0.030) == pytest.approx(math.radians(30))
    offset = BaseLinkage(closed_position_m=0.002)
    assert offset.link_angle_rad(0.032) == pytest.approx(math.radians(30))


def test_a_position_out_of_reach_is_refused_with_the_reach():
    with pytest.raises(
        ValueError, match=r"80.0 mm is out of the base linkage's reach \[0.0, 60.0\]"
    ):
        BASE.link_angle_rad(0.080)
    with pytest.raises(ValueError, match="out of the base linkage's reach"):
        BaseLinkage(closed_position_m=0.005).link_angle_rad(0.0)


def test_a_servo_goal_may_aim_past_full_close_but_not_beyond_the_stop():
    assert BASE.goal_link_angle_rad(0.030) == pytest.approx(math.radians(30))
    assert BASE.goal_link_angle_rad(0.080) == pytest.approx(math.pi / 2)  # the link's stop
    past = BASE.goal_link_angle_rad(-0.001)  # a squeeze aimed 1 mm past the mid-plane
    assert past < 0.0 and BASE.position_m(past) == pytest.approx(-0.001)
    farthest = BASE.position_m(BASE.goal_link_angle_rad(-0.050))
    assert farthest == pytest.approx(-GRIP_PAST_MIDPLANE_M)
    offset = BaseLinkage(closed_position_m=0.005)
    assert offset.position_m(offset.goal_link_angle_rad(0.0)) == pytest.approx(0.003)


def test_the_stall_torque_gives_the_papers_68_3_n_at_full_close():
    assert BASE.force_n(4.1, 0.0) == pytest.approx(68.33, abs=0.01)  # 4.1 N m / 60 mm
    assert BASE.current_a(68.3, 0.0) == pytest.approx(2.3 * 68.3 * 0.060 / 4.1)


def test_the_lever_shortens_as_the_link_turns():
    sixty = math.radians(60)
    assert BASE.torque_n_m(10.0, sixty) == pytest.approx(0.30)  # 10 N x 60 mm x cos 60 deg
    assert BASE.current_a(10.0, sixty) == pytest.approx(BASE.current_a(10.0, 0.0) / 2)
    measured = BASE.current_a(12.0, sixty)
    assert BASE.force_from_current_n(measured, sixty) == pytest.approx(12.0)
    with pytest.raises(ValueError, match="dead point"):
        BASE.force_n(1.0, math.pi / 2)


def test_the_pivot_turns_one_to_one_within_ninety_degrees():
    pivot = PivotLinkage()
    assert pivot.pivot_rad(0.7) == 0.7 and pivot.motor_rad(-0.7) == -0.7
    assert pivot.motor_rad(math.pi / 2) == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="pivot 95.0 deg is beyond the five-bar's \\+-90 deg"):
        pivot.motor_rad(math.radians(95))


def test_the_roller_turns_once_per_331_motor_turns():
    gears = RollerGearTrain()
    assert gears.roller_rad(331.0) == pytest.approx(1.0)
    assert gears.motor_rad(2.0) == pytest.approx(662.0)


def test_a_linkage_without_a_link_is_refused():
    with pytest.raises(ValueError, match="input_link_m > 0"):
        BaseLinkage(input_link_m=0.0)
