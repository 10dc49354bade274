"""The simulated UR5e TCP's trajectory: where the flange is at each physics step.

Pure kinematics, no MuJoCo: a motion (straight move with a trapezoidal speed profile,
constant twist, servo target, wrist turn, controlled stop) advances the pose by `dt_s`
under the limits it was started with. arm.py feeds each step's pose into the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trrg_bt.rotations import (
    interpolate_rotation,
    rotate_about_z,
    rotate_toward,
    rotation_angle,
    rotation_matrix,
    rotation_vector,
)


@dataclass
class MoveLinear:
    start_position_m: np.ndarray
    target_position_m: np.ndarray
    start_rotation: np.ndarray
    target_rotation: np.ndarray
    speed_m_s: float  # rad/s for a pure rotation, as URScript's movel reads it
    accel_m_s2: float
    speed_now: float = 0.0  # along the path (m/s, or rad/s when only turning)


@dataclass
class SpeedLinear:
    linear_m_s: np.ndarray
    angular_rad_s: np.ndarray
    accel_m_s2: float  # the angular velocity ramps at the same rate in rad/s^2


@dataclass
class Servo:
    target_position_m: np.ndarray
    target_rotation: np.ndarray
    max_speed_m_s: float
    max_rotation_speed_rad_s: float


@dataclass
class RotateWrist:
    remaining_rad: float
    speed_rad_s: float
    accel_rad_s2: float
    speed_now: float = 0.0


@dataclass
class Stopping:
    decel_m_s2: float


Motion = MoveLinear | SpeedLinear | Servo | RotateWrist | Stopping


class TcpMotion:
    """The TCP pose and velocity, advanced by the current motion (None: standing still)."""

    def __init__(self, position_m: np.ndarray, rotation: np.ndarray):
        self.position_m = np.array(position_m, dtype=float)
        self.rotation = np.array(rotation, dtype=float)
        self.linear_m_s = np.zeros(3)
        self.angular_rad_s = np.zeros(3)  # base frame
        self.motion: Motion | None = None

    @property
    def moving(self) -> bool:
        return self.motion is not None

    def halt(self) -> None:
        """Stand still at once (a protective stop)."""
        self.motion = None
        self.linear_m_s = np.zeros(3)
        self.angular_rad_s = np.zeros(3)

    def advance(self, dt_s: float) -> None:
        """Move for `dt_s` under the current motion; the velocities are the step's secants."""
        motion = self.motion
        if motion is None or dt_s <= 0:
            return
        position_before, rotation_before = self.position_m, self.rotation
        if isinstance(motion, MoveLinear):
            done = self._move(motion, dt_s)
        elif isinstance(motion, SpeedLinear):
            done = self._speed(motion, dt_s)
        elif isinstance(motion, Servo):
            done = self._servo(motion, dt_s)
        elif isinstance(motion, RotateWrist):
            done = self._wrist(motion, dt_s)
        else:
            done = self._stop(motion, dt_s)
        if not isinstance(motion, (SpeedLinear, Stopping)):  # those keep their own velocity
            self.linear_m_s = (self.position_m - position_before) / dt_s
            self.angular_rad_s = rotation_vector(self.rotation @ rotation_before.T) / dt_s
        if done:
            self.halt()

    # --- motions ---------------------------------------------------------------------
    def _move(self, motion: MoveLinear, dt_s: float) -> bool:
        """Trapezoidal speed along the line; the orientation follows the progress."""
        total_m = float(np.linalg.norm(motion.target_position_m - motion.start_position_m))
        if total_m < 1e-12:  # orientation only
            remaining_rad = rotation_angle(self.rotation.T @ motion.target_rotation)
            motion.speed_now = _profile_speed(
                motion.speed_now, remaining_rad, motion.speed_m_s, motion.accel_m_s2, dt_s
            )
            self.rotation = rotate_toward(
                self.rotation, motion.target_rotation, motion.speed_now * dt_s
            )
            return rotation_angle(self.rotation.T @ motion.target_rotation) < 1e-12
        remaining = motion.target_position_m - self.position_m
        distance_m = float(np.linalg.norm(remaining))
        motion.speed_now = _profile_speed(
            motion.speed_now, distance_m, motion.speed_m_s, motion.accel_m_s2, dt_s
        )
        step_m = motion.speed_now * dt_s
        if step_m >= distance_m - 1e-12:
            self.position_m = motion.target_position_m.copy()
            self.rotation = motion.target_rotation.copy()
            return True
        self.position_m = self.position_m + remaining * (step_m / distance_m)
        progress = 1.0 - (distance_m - step_m) / total_m
        self.rotation = interpolate_rotation(
            motion.start_rotation, motion.target_rotation, progress
        )
        return False

    def _speed(self, motion: SpeedLinear, dt_s: float) -> bool:
        step = motion.accel_m_s2 * dt_s
        linear = _toward(self.linear_m_s, motion.linear_m_s, step)
        angular = _toward(self.angular_rad_s, motion.angular_rad_s, step)
        self.position_m = self.position_m + (self.linear_m_s + linear) / 2.0 * dt_s
        self.rotation = rotation_matrix((self.angular_rad_s + angular) / 2.0 * dt_s) @ self.rotation
        self.linear_m_s, self.angular_rad_s = linear, angular
        return False

    def _servo(self, motion: Servo, dt_s: float) -> bool:
        self.position_m = _toward(
            self.position_m, motion.target_position_m, motion.max_speed_m_s * dt_s
        )
        self.rotation = rotate_toward(
            self.rotation, motion.target_rotation, motion.max_rotation_speed_rad_s * dt_s
        )
        return False  # a servo target is tracked until the next command

    def _wrist(self, motion: RotateWrist, dt_s: float) -> bool:
        remaining = abs(motion.remaining_rad)
        motion.speed_now = _profile_speed(
            motion.speed_now, remaining, motion.speed_rad_s, motion.accel_rad_s2, dt_s
        )
        step = min(remaining, motion.speed_now * dt_s)
        step = math.copysign(step, motion.remaining_rad)
        self.rotation = self.rotation @ rotate_about_z(step)  # about the tool z axis
        motion.remaining_rad -= step
        return abs(motion.remaining_rad) < 1e-12

    def _stop(self, motion: Stopping, dt_s: float) -> bool:
        """Constant deceleration of both velocities to a standstill."""
        step = motion.decel_m_s2 * dt_s
        linear = _toward(self.linear_m_s, np.zeros(3), step)
        angular = _toward(self.angular_rad_s, np.zeros(3), step)
        self.position_m = self.position_m + (self.linear_m_s + linear) / 2.0 * dt_s
        self.rotation = rotation_matrix((self.angular_rad_s + angular) / 2.0 * dt_s) @ self.rotation
        self.linear_m_s, self.angular_rad_s = linear, angular
        return not (np.any(linear) or np.any(angular))


def _profile_speed(speed: float, remaining: float, max_speed: float, accel: float, dt: float):
    """Next speed of a trapezoidal profile: accelerate, cruise, brake to stop at the end."""
    wanted = min(max_speed, math.sqrt(2.0 * accel * max(remaining, 0.0)))
    if abs(wanted - speed) <= accel * dt:
        return max(wanted, accel * dt / 2) if remaining > 0 else 0.0
    return speed + math.copysign(accel * dt, wanted - speed)


def _toward(value: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    delta = target - value
    length = float(np.linalg.norm(delta))
    if length <= max_step:
        return np.array(target, dtype=float)
    return value + delta * (max_step / length)
