"""A kinematic UR5e TCP for the mock: the HAL `Arm` with limited speed and acceleration.

No joints, no dynamics: the TCP pose follows the last command under the UR5e limits
below, so trees that move the arm run and stop the same way they would on the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trrg_bt.drivers.command_log import CommandLog
from trrg_bt.hal import (
    MAX_TCP_ACCEL_M_S2,
    MAX_TCP_ROTATION_SPEED_RAD_S,
    MAX_TCP_SPEED_M_S,
    Arm,
    ArmState,
    Clock,
    Pose,
)
from trrg_bt.rotations import (
    interpolate_rotation,
    rotate_about_z,
    rotate_toward,
    rotation_angle,
    rotation_matrix,
    rotation_vector,
)

from .kinematics import move_toward, move_toward_vector

# Chosen limits, documented rather than measured: the UR5e data sheet gives a typical
# TCP speed of 1 m/s and wrist joints of 180 deg/s; commands above these are clamped.
MAX_STOP_DECEL_M_S2 = 20.0
REACH_M = 0.85  # from the base origin; targets beyond it are refused


@dataclass
class _MoveLinear:
    start_position_m: np.ndarray
    target_position_m: np.ndarray
    start_rotation: np.ndarray
    target_rotation: np.ndarray
    speed_m_s: float
    accel_m_s2: float


@dataclass
class _SpeedLinear:
    linear_m_s: np.ndarray
    angular_rad_s: np.ndarray
    accel_m_s2: float


@dataclass
class _Servo:
    target_position_m: np.ndarray
    target_rotation: np.ndarray


@dataclass
class _RotateWrist:
    remaining_rad: float
    speed_rad_s: float


@dataclass
class _Stopping:
    decel_m_s2: float


class MockArm(Arm):
    """Commands return at once and are logged; `advance(dt_s)` moves the TCP."""

    def __init__(self, clock: Clock, log: CommandLog, start_pose: Pose):
        self._clock = clock
        self._log = log
        self.position_m = np.array(start_pose.position_m, dtype=float)
        self.rotation = rotation_matrix(start_pose.rotation_rad)
        self._rotvec = np.array(start_pose.rotation_rad, dtype=float)
        self.linear_m_s = np.zeros(3)
        self.angular_rad_s = np.zeros(3)
        self._motion: Any = None
        self.protective_stop_active = False

    # --- HAL -------------------------------------------------------------------------
    def read(self) -> ArmState:
        return ArmState(
            stamp_s=self._clock.now_s(),
            tcp_pose=self.pose(),
            tcp_speed=(*self.linear_m_s.tolist(), *self.angular_rad_s.tolist()),
            moving=self.moving,
            protective_stop=self.protective_stop_active,
        )

    def move_linear(self, pose: Pose, speed_m_s: float, accel_m_s2: float) -> None:
        self._record("move_linear", pose=pose, speed_m_s=speed_m_s, accel_m_s2=accel_m_s2)
        target_m = self._reachable(pose)
        speed_m_s = _positive("move_linear speed_m_s", speed_m_s, MAX_TCP_SPEED_M_S)
        accel_m_s2 = _positive("move_linear accel_m_s2", accel_m_s2, MAX_TCP_ACCEL_M_S2)
        if self.protective_stop_active:
            return
        self._motion = _MoveLinear(
            self.position_m.copy(),
            target_m,
            self.rotation.copy(),
            rotation_matrix(pose.rotation_rad),
            speed_m_s,
            accel_m_s2,
        )

    def speed_linear(self, twist: tuple[float, ...], accel_m_s2: float) -> None:
        self._record("speed_linear", twist=tuple(twist), accel_m_s2=accel_m_s2)
        if len(twist) != 6 or not all(math.isfinite(v) for v in twist):
            raise ValueError(f"speed_linear twist needs 6 finite numbers, got {twist!r}")
        accel_m_s2 = _positive("speed_linear accel_m_s2", accel_m_s2, MAX_TCP_ACCEL_M_S2)
        if self.protective_stop_active:
            return
        linear = _clamp_norm(np.array(twist[:3], dtype=float), MAX_TCP_SPEED_M_S)
        angular = _clamp_norm(np.array(twist[3:], dtype=float), MAX_TCP_ROTATION_SPEED_RAD_S)
        self._motion = _SpeedLinear(linear, angular, accel_m_s2)

    def servo_pose(self, pose: Pose) -> None:
        self._record("servo_pose", pose=pose)
        target_m = self._reachable(pose)
        if self.protective_stop_active:
            return
        self._motion = _Servo(target_m, rotation_matrix(pose.rotation_rad))

    def rotate_wrist(self, angle_rad: float, speed_rad_s: float) -> None:
        self._record("rotate_wrist", angle_rad=angle_rad, speed_rad_s=speed_rad_s)
        if not math.isfinite(angle_rad):
            raise ValueError(f"rotate_wrist angle_rad must be finite, got {angle_rad}")
        speed = _positive("rotate_wrist speed_rad_s", speed_rad_s, MAX_TCP_ROTATION_SPEED_RAD_S)
        if self.protective_stop_active:
            return
        self._motion = _RotateWrist(angle_rad, speed)

    def stop(self, decel_m_s2: float = 2.0) -> None:
        self._record("stop", decel_m_s2=decel_m_s2)
        decel_m_s2 = _positive("stop decel_m_s2", decel_m_s2, MAX_STOP_DECEL_M_S2)
        self.angular_rad_s = np.zeros(3)
        self._motion = _Stopping(decel_m_s2) if np.any(self.linear_m_s) else None

    # --- mock side -------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        if isinstance(self._motion, (_MoveLinear, _RotateWrist)):
            return True
        return bool(np.any(self.linear_m_s) or np.any(self.angular_rad_s))

    def pose(self) -> Pose:
        return Pose(tuple(self.position_m.tolist()), tuple(self._rotvec.tolist()))

    def enter_protective_stop(self) -> None:
        """Halt at once, as the UR controller does; motion commands are ignored after."""
        self.protective_stop_active = True
        self._motion = None
        self.linear_m_s = np.zeros(3)
        self.angular_rad_s = np.zeros(3)

    def advance(self, dt_s: float) -> None:
        """Move the TCP for `dt_s` under the current command."""
        if dt_s <= 0 or self._motion is None:
            return
        position_before = self.position_m.copy()
        rotation_before = self.rotation.copy()
        motion = self._motion
        done = False
        if isinstance(motion, _MoveLinear):
            done = self._advance_move(motion, dt_s)
        elif isinstance(motion, _SpeedLinear):
            self.linear_m_s = move_toward_vector(
                self.linear_m_s, motion.linear_m_s, motion.accel_m_s2 * dt_s
            )
            self.position_m = self.position_m + self.linear_m_s * dt_s
            self.rotation = rotation_matrix(motion.angular_rad_s * dt_s) @ self.rotation
        elif isinstance(motion, _Servo):
            self.position_m = move_toward_vector(
                self.position_m, motion.target_position_m, MAX_TCP_SPEED_M_S * dt_s
            )
            self.rotation = rotate_toward(
                self.rotation, motion.target_rotation, MAX_TCP_ROTATION_SPEED_RAD_S * dt_s
            )
        elif isinstance(motion, _RotateWrist):
            step = min(abs(motion.remaining_rad), motion.speed_rad_s * dt_s)
            step = math.copysign(step, motion.remaining_rad)
            self.rotation = self.rotation @ rotate_about_z(step)  # about the tool z axis
            motion.remaining_rad -= step
            done = abs(motion.remaining_rad) < 1e-12
        elif isinstance(motion, _Stopping):
            done = self._advance_stop(motion, dt_s)
        if not isinstance(motion, (_SpeedLinear, _Stopping)):
            self.linear_m_s = (self.position_m - position_before) / dt_s
        if not isinstance(motion, _Stopping):
            self.angular_rad_s = rotation_vector(self.rotation @ rotation_before.T) / dt_s
        if not np.array_equal(self.rotation, rotation_before):
            self._rotvec = rotation_vector(self.rotation)
        if done:
            self._motion = None
            self.linear_m_s = np.zeros(3)
            self.angular_rad_s = np.zeros(3)

    def _advance_stop(self, motion: _Stopping, dt_s: float) -> bool:
        """Constant deceleration along the current direction until standstill."""
        speed = float(np.linalg.norm(self.linear_m_s))
        if speed == 0.0:
            return True
        direction = self.linear_m_s / speed
        slower = max(0.0, speed - motion.decel_m_s2 * dt_s)
        if slower > 0.0:
            distance_m = (speed + slower) / 2.0 * dt_s
        else:
            distance_m = speed * speed / (2.0 * motion.decel_m_s2)
        self.position_m = self.position_m + direction * distance_m
        self.linear_m_s = direction * slower
        return slower == 0.0

    def _advance_move(self, motion: _MoveLinear, dt_s: float) -> bool:
        """Trapezoidal speed along the line; orientation interpolated with progress."""
        total_m = float(np.linalg.norm(motion.target_position_m - motion.start_position_m))
        if total_m < 1e-12:  # orientation only: UR reads the speed as rad/s
            speed_rad_s = min(motion.speed_m_s, MAX_TCP_ROTATION_SPEED_RAD_S)
            self.rotation = rotate_toward(self.rotation, motion.target_rotation, speed_rad_s * dt_s)
            return rotation_angle(self.rotation.T @ motion.target_rotation) < 1e-12
        remaining = motion.target_position_m - self.position_m
        distance_m = float(np.linalg.norm(remaining))
        speed_now = float(np.linalg.norm(self.linear_m_s))
        wanted = min(motion.speed_m_s, math.sqrt(2.0 * motion.accel_m_s2 * distance_m))
        speed = move_toward(speed_now, wanted, motion.accel_m_s2 * dt_s)
        step_m = speed * dt_s
        if step_m >= distance_m or distance_m < 1e-12:
            self.position_m = motion.target_position_m.copy()
            self.rotation = motion.target_rotation.copy()
            return True
        self.position_m = self.position_m + remaining * (step_m / distance_m)
        progress = 1.0 - (distance_m - step_m) / total_m
        self.rotation = interpolate_rotation(
            motion.start_rotation, motion.target_rotation, progress
        )
        return False

    def _record(self, call: str, **args: Any) -> None:
        self._log.record(self._clock.now_s(), "arm", call, args)

    def _reachable(self, pose: Pose) -> np.ndarray:
        values = pose.as_list()
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"arm target pose must be finite, got {values}")
        target = np.array(pose.position_m, dtype=float)
        distance = float(np.linalg.norm(target))
        if distance > REACH_M:
            raise ValueError(
                f"arm target {tuple(round(v, 3) for v in pose.position_m)} is {distance:.3f} m"
                f" from the base, beyond the UR5e's {REACH_M} m reach"
            )
        return target


def _positive(what: str, value: float, limit: float) -> float:
    """A speed/acceleration argument: must be > 0; values above the limit are clamped."""
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{what} must be a positive number, got {value}")
    return min(value, limit)


def _clamp_norm(vector: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(vector))
    return vector * (limit / norm) if norm > limit else vector
