"""What the hand's motor boards do between ticks: setpoints and limits, every physics step.

The HAL command is latched; each physics step turns it into actuator inputs the way the
real drives would: the base setpoint follows a trapezoidal profile that starts from the
present position whenever the goal changes (as a Dynamixel's does), with velocity feed-
forward, and its force limit (the current limit) is written into the actuator's force
range, rising at most at the grip ramp rate and falling at once; the pivot setpoint moves
at its rate; the roller's `intvelocity` actuator gets a motor speed (velocity mode) or
the speed that walks its setpoint to the target angle (position mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from trrg_bt.drivers.rate_limit import move_toward
from trrg_bt.drivers.sim.config import HandParams
from trrg_bt.drivers.sim.physics.model import FingerIds
from trrg_bt.hal.hand import FingerCommand, HandCommand
from trrg_bt.hand_model.limits import (
    FINGERS,
    GRIP_PAST_MIDPLANE_M,
    MAX_GRIP_FORCE_N,
    MAX_GRIP_POSITION_M,
    PIVOT_LIMIT_RAD,
)


@dataclass
class _FingerDrive:
    """One finger's drive state (mutable, inside the drives only)."""

    grip_setpoint_m: float
    force_limit_n: float  # applied to the actuator now
    grip_target_m: float  # the command's, to see when it changes
    pivot_setpoint_rad: float
    roller_setpoint_rad: float  # the integrated motor setpoint, at the roller
    roller_speed_rad_s: float = 0.0  # commanded this step
    grip_velocity_m_s: float = 0.0  # of the setpoint


class HandDrives:
    """Setpoint generation for both fingers; `apply` runs before every physics step."""

    def __init__(
        self,
        hand: HandParams,
        ids: dict[str, FingerIds],
        grip_start_m: tuple[float, float],
        pivot_start_rad: tuple[float, float],
    ):
        self._hand = hand
        self._ids = ids
        start_limit_n = FingerCommand().grip_force_limit_n
        read_grip_m = [
            grip - error for grip, error in zip(grip_start_m, hand.grip_zero_error_m, strict=True)
        ]  # setpoints are in the base joint's read frame, as the servo's are
        self.fingers = {
            name: _FingerDrive(grip, start_limit_n, grip, pivot, 0.0)
            for name, grip, pivot in zip(FINGERS, read_grip_m, pivot_start_rad, strict=True)
        }
        self.command = HandCommand(
            {
                name: FingerCommand(
                    grip_position_m=d.grip_setpoint_m,
                    grip_force_limit_n=start_limit_n,
                    pivot_rad=d.pivot_setpoint_rad,
                )
                for name, d in self.fingers.items()
            }
        )
        self._steady = False

    @property
    def steady(self) -> bool:
        """True when the last `apply` changed no setpoint or limit: its inputs hold as they are.

        The backend then steps MuJoCo several times without calling `apply` (see `coast`).
        """
        return self._steady

    def coast(self, steps: int, dt_s: float) -> None:
        """Account for `steps` physics steps taken with the inputs left as they were."""
        for drive in self.fingers.values():
            drive.roller_setpoint_rad += drive.roller_speed_rad_s * dt_s * steps

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, dt_s: float) -> None:
        """Write one step's actuator inputs (ctrl, grip force range) into the model/data."""
        hand = self._hand
        steady = True
        for name, drive, zero_error_rad, grip_error_m, motion_scale in zip(
            FINGERS,
            self.fingers.values(),
            hand.pivot_zero_error_rad,
            hand.grip_zero_error_m,
            hand.roller_motion_scale,
            strict=True,
        ):
            ids, cmd = self._ids[name], self.command.fingers[name]
            # base joint: profile-limited setpoint, velocity feed-forward, current limit
            grip_before, limit_before = drive.grip_setpoint_m, drive.force_limit_n
            pivot_before, roller_speed_before = drive.pivot_setpoint_rad, drive.roller_speed_rad_s
            target_m = _grip_target(cmd)
            if target_m != drive.grip_target_m:  # a new goal: the profile starts from here
                drive.grip_target_m = target_m
                drive.grip_setpoint_m = float(data.qpos[ids.grip_qpos]) - grip_error_m
                drive.grip_velocity_m_s = float(data.qvel[ids.grip_dof])
            velocity_before = drive.grip_velocity_m_s
            drive.grip_setpoint_m, drive.grip_velocity_m_s = _trapezoid(
                drive.grip_setpoint_m,
                velocity_before,
                target_m,
                hand.grip_speed_m_s,
                hand.grip_accel_m_s2,
                dt_s,
            )
            # the damping acts on this step's start velocity: feed that one forward
            feed_forward_m = hand.grip_kv_n_s_m / hand.grip_kp_n_m * velocity_before
            data.ctrl[ids.grip_actuator] = drive.grip_setpoint_m + grip_error_m + feed_forward_m
            wanted_n = _force_limit(cmd)
            if wanted_n < drive.force_limit_n:
                drive.force_limit_n = wanted_n
            else:
                drive.force_limit_n = min(
                    wanted_n, drive.force_limit_n + hand.grip_force_ramp_n_s * dt_s
                )
            model.actuator_forcerange[ids.grip_actuator, 0] = -drive.force_limit_n
            model.actuator_forcerange[ids.grip_actuator, 1] = drive.force_limit_n
            # pivot: rate-limited position setpoint
            before = drive.pivot_setpoint_rad
            drive.pivot_setpoint_rad = move_toward(
                before, _pivot_target(cmd), hand.pivot_speed_rad_s * dt_s
            )
            pivot_ff = hand.pivot_kv_n_m_s_rad / hand.pivot_kp_n_m_rad
            data.ctrl[ids.pivot_actuator] = (
                drive.pivot_setpoint_rad
                + zero_error_rad
                + pivot_ff * (drive.pivot_setpoint_rad - before) / dt_s
            )
            # roller: motor speed command to the integrated-velocity servo
            max_speed = hand.roller_max_speed_rad_s
            if cmd.roller_angle_rad is None:
                speed = min(max(cmd.roller_velocity_rad_s, -max_speed), max_speed)
            else:
                error = cmd.roller_angle_rad - drive.roller_setpoint_rad
                speed = min(max(error / dt_s, -max_speed), max_speed)
            drive.roller_speed_rad_s = speed
            drive.roller_setpoint_rad += speed * dt_s
            data.ctrl[ids.roller_actuator] = speed * motion_scale * hand.roller_gear_ratio
            steady = steady and (
                grip_before == drive.grip_setpoint_m
                and drive.grip_velocity_m_s == 0.0
                and limit_before == drive.force_limit_n
                and pivot_before == drive.pivot_setpoint_rad
                and (cmd.roller_angle_rad is None or speed == 0.0)
                and roller_speed_before == speed
            )
        self._steady = steady

    def pivot_zero_error_rad(self, finger: str) -> float:
        """How far `finger`'s pivot truly sits from where its encoder says."""
        return self._hand.pivot_zero_error_rad[FINGERS.index(finger)]

    def grip_zero_error_m(self, finger: str) -> float:
        """How far `finger`'s roller surface truly is from where its base joint reads."""
        return self._hand.grip_zero_error_m[FINGERS.index(finger)]

    def roller_motion_scale(self, finger: str) -> float:
        """How far `finger`'s roller truly turns per radian its motor encoder reports."""
        return self._hand.roller_motion_scale[FINGERS.index(finger)]

    def force_limit_n(self, finger: str) -> float:
        """The current limit the base actuator has now (after the ramp)."""
        return self.fingers[finger].force_limit_n


def _trapezoid(
    position: float, velocity: float, target: float, max_speed: float, accel: float, dt: float
) -> tuple[float, float]:
    """One step of a trapezoidal profile to `target`: (position, velocity) after `dt`."""
    error = target - position
    if error == 0.0 and abs(velocity) <= accel * dt:
        return target, 0.0
    wanted = math.copysign(min(max_speed, math.sqrt(2.0 * accel * abs(error))), error)
    velocity += min(max(wanted - velocity, -accel * dt), accel * dt)
    position += velocity * dt
    if (target - position) * error <= 0.0:  # arrived (braking is done by then)
        return target, 0.0
    return position, velocity


def _grip_target(cmd: FingerCommand) -> float:
    return min(max(cmd.grip_position_m, -GRIP_PAST_MIDPLANE_M), MAX_GRIP_POSITION_M)


def _force_limit(cmd: FingerCommand) -> float:
    value = cmd.grip_force_limit_n
    return min(max(value, 0.0), MAX_GRIP_FORCE_N) if np.isfinite(value) else 0.0


def _pivot_target(cmd: FingerCommand) -> float:
    return min(max(cmd.pivot_rad, -PIVOT_LIMIT_RAD), PIVOT_LIMIT_RAD)
