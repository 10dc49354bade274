"""The transmissions between the hand's motors and its joints, so a tree's grip position,
grip force, pivot angle and roller speed mean the same on the real hand as in the HAL.

- Base joint: the Dynamixel turns the input link of a parallelogram four-bar; the roller
  head translates on a circle of the link's length without turning, so the roller's
  distance to the hand's mid-plane is `closed_position_m + L sin(theta)`, theta being the
  link's angle from where it stands at full close (vertical, in the paper). A normal force
  F at the roller needs the servo torque `F L cos(theta)` (virtual work).
- Pivot: a five-bar parallelogram, which turns the roller head by the angle its motor's
  output turns (1:1), within +-90 deg.
- Roller: spur gears of 331:1 (paper), which also make it non-backdrivable.

Defaults: the input link is Table 1's L2 = 60 mm. The paper's 68.3 N at full close is the
XM430-W350's 4.1 N m stall torque (12 V, 2.3 A) over 60 mm, which places the link there.
The lever shortens as the link turns, so full close is where a force needs the most
current, and the HAL's 68.3 N cap can be reached at every opening.
Table 1 gives no other bar length, and a 60 mm link cannot open a finger by the paper's
80 mm (160 mm between the rollers): it reaches 60 mm at the link's horizontal. Labs measure
their hand's link and closed position and set them in the hardware file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trrg_bt.hand_model.limits import GRIP_PAST_MIDPLANE_M, PIVOT_LIMIT_RAD

ROLLER_GEAR_RATIO = 331.0  # paper: motor turns per roller turn
XM430_STALL_TORQUE_N_M = 4.1  # at 12 V (ROBOTIS e-Manual)
XM430_STALL_CURRENT_A = 2.3  # at 12 V
XM430_TORQUE_PER_CURRENT_N_M_A = XM430_STALL_TORQUE_N_M / XM430_STALL_CURRENT_A


@dataclass(frozen=True)
class BaseLinkage:
    """One finger's base joint: servo angle <-> roller position, grip force <-> current."""

    input_link_m: float = 0.060  # Table 1's L2
    closed_position_m: float = 0.0  # roller surface to the mid-plane at full close
    max_link_angle_rad: float = math.pi / 2  # the link's stop, from its closed angle
    torque_per_current_n_m_a: float = XM430_TORQUE_PER_CURRENT_N_M_A

    def __post_init__(self) -> None:
        if not (self.input_link_m > 0 and 0 < self.max_link_angle_rad <= math.pi / 2):
            raise ValueError(
                f"a base linkage needs input_link_m > 0 and 0 < max_link_angle_rad <= pi/2,"
                f" got {self.input_link_m} m and {self.max_link_angle_rad} rad"
            )

    @property
    def max_position_m(self) -> float:
        """The roller's farthest distance from the mid-plane, at the link's stop."""
        return self.position_m(self.max_link_angle_rad)

    def position_m(self, link_angle_rad: float) -> float:
        """Roller surface to the mid-plane with the link `link_angle_rad` from closed."""
        return self.closed_position_m + self.input_link_m * math.sin(link_angle_rad)

    def link_angle_rad(self, position_m: float) -> float:
        """The link angle (from closed) that puts the roller `position_m` from the mid-plane.

        Raises:
            ValueError: the position is out of the linkage's reach.
        """
        reach = (position_m - self.closed_position_m) / self.input_link_m
        if not -1e-12 <= reach <= math.sin(self.max_link_angle_rad) + 1e-12:
            raise ValueError(
                f"grip position {position_m * 1000:.1f} mm is out of the base linkage's reach"
                f" [{self.closed_position_m * 1000:.1f}, {self.max_position_m * 1000:.1f}] mm"
            )
        return math.asin(min(max(reach, 0.0), 1.0))

    def goal_link_angle_rad(self, position_m: float) -> float:
        """The link angle a servo goal for grip `position_m` is set to: within reach, as
        `link_angle_rad` (beyond it, the stop); short of full close, as far past it (up to
        GRIP_PAST_MIDPLANE_M), so that a squeeze aimed past the mid-plane ends at the
        current limit, not short of a thin object."""
        past_m = self.closed_position_m - position_m
        if past_m <= 0.0:
            return self.link_angle_rad(min(position_m, self.max_position_m))
        return -math.asin(min(past_m, GRIP_PAST_MIDPLANE_M) / self.input_link_m)

    def torque_n_m(self, force_n: float, link_angle_rad: float) -> float:
        """The servo torque that presses the roller on an object with `force_n`."""
        return force_n * self.input_link_m * math.cos(link_angle_rad)

    def force_n(self, torque_n_m: float, link_angle_rad: float) -> float:
        """The normal force at the roller that the servo torque `torque_n_m` gives."""
        lever_m = self.input_link_m * math.cos(link_angle_rad)
        if lever_m <= 1e-9:
            raise ValueError("the link is at its dead point: its torque gives no grip force")
        return torque_n_m / lever_m

    def current_a(self, force_n: float, link_angle_rad: float) -> float:
        """The servo current for a grip force of `force_n` at `link_angle_rad`."""
        return self.torque_n_m(force_n, link_angle_rad) / self.torque_per_current_n_m_a

    def force_from_current_n(self, current_a: float, link_angle_rad: float) -> float:
        """The grip force a measured servo current means at `link_angle_rad`."""
        return self.force_n(current_a * self.torque_per_current_n_m_a, link_angle_rad)


@dataclass(frozen=True)
class PivotLinkage:
    """The pivot's five-bar parallelogram: the head turns as its motor's output does."""

    ratio: float = 1.0  # pivot turns per motor-output turn
    limit_rad: float = PIVOT_LIMIT_RAD

    def pivot_rad(self, motor_rad: float) -> float:
        return motor_rad * self.ratio

    def motor_rad(self, pivot_rad: float) -> float:
        """The motor angle for `pivot_rad`; ValueError beyond the +-limit."""
        if abs(pivot_rad) > self.limit_rad + 1e-9:
            raise ValueError(
                f"pivot {math.degrees(pivot_rad):.1f} deg is beyond the five-bar's"
                f" +-{math.degrees(self.limit_rad):.0f} deg"
            )
        return pivot_rad / self.ratio


@dataclass(frozen=True)
class RollerGearTrain:
    """The roller's spur gears: the motor turns `ratio` times per roller turn."""

    ratio: float = ROLLER_GEAR_RATIO

    def roller_rad(self, motor_rad: float) -> float:
        return motor_rad / self.ratio

    def motor_rad(self, roller_rad: float) -> float:
        return roller_rad * self.ratio
