"""The HAL `Arm` for the simulator: a kinematic UR5e TCP that carries the hand.

The flange is a free body whose pose and velocity are prescribed every physics step
(an armature of 1e3 kg makes contact reactions negligible). Not a mocap body: MuJoCo
moves a mocap body by teleporting it with zero velocity, so friction at a held object
would see the hand standing still while it moves, and the object would slip out.

Limits are chosen from the UR5e data sheet and documented rather than measured:
TCP speed 1 m/s, wrist joints 180 deg/s, reach 850 mm. Commands above a limit are
clamped; targets beyond the reach are refused.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trrg_bt.drivers.command_log import CommandLog
from trrg_bt.hal import Arm, ArmState, Clock, Pose
from trrg_bt.rotations import matrix_quat, rotation_matrix, rotation_vector

from .tcp_motion import MoveLinear, RotateWrist, Servo, SpeedLinear, Stopping, TcpMotion

MAX_TCP_SPEED_M_S = 1.0
MAX_TCP_ACCEL_M_S2 = 5.0
MAX_STOP_DECEL_M_S2 = 20.0
MAX_TCP_ROTATION_SPEED_RAD_S = math.pi
WRIST_ACCEL_RAD_S2 = 10.0  # rotate_wrist ramps its speed at this rate
REACH_M = 0.85  # from the base origin


class SimArm(Arm):
    """Commands return at once and are logged; the backend advances the motion per step."""

    def __init__(self, clock: Clock, log: CommandLog, start_pose: Pose):
        self._clock = clock
        self._log = log
        self._tcp = TcpMotion(
            np.array(start_pose.position_m, dtype=float), rotation_matrix(start_pose.rotation_rad)
        )
        self._rotvec = np.array(start_pose.rotation_rad, dtype=float)
        self._rotation_of_rotvec = self._tcp.rotation.copy()
        self.protective_stop_active = False

    # --- HAL -------------------------------------------------------------------------
    def read(self) -> ArmState:
        return ArmState(
            stamp_s=self._clock.now_s(),
            tcp_pose=self.pose(),
            tcp_speed=(*self._tcp.linear_m_s.tolist(), *self._tcp.angular_rad_s.tolist()),
            moving=self.moving,
            protective_stop=self.protective_stop_active,
        )

    def move_linear(self, pose: Pose, speed_m_s: float, accel_m_s2: float) -> None:
        self._record("move_linear", pose=pose, speed_m_s=speed_m_s, accel_m_s2=accel_m_s2)
        target_m = _reachable(pose)
        speed_m_s = _positive("move_linear speed_m_s", speed_m_s, MAX_TCP_SPEED_M_S)
        accel_m_s2 = _positive("move_linear accel_m_s2", accel_m_s2, MAX_TCP_ACCEL_M_S2)
        if self.protective_stop_active:
            return
        tcp = self._tcp
        if np.allclose(target_m, tcp.position_m, atol=1e-12):
            speed_m_s = min(speed_m_s, MAX_TCP_ROTATION_SPEED_RAD_S)
        tcp.motion = MoveLinear(
            tcp.position_m.copy(),
            target_m,
            tcp.rotation.copy(),
            rotation_matrix(pose.rotation_rad),
            speed_m_s,
            accel_m_s2,
            speed_now=float(np.linalg.norm(tcp.linear_m_s)),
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
        self._tcp.motion = SpeedLinear(linear, angular, accel_m_s2)

    def servo_pose(self, pose: Pose) -> None:
        self._record("servo_pose", pose=pose)
        target_m = _reachable(pose)
        if self.protective_stop_active:
            return
        self._tcp.motion = Servo(
            target_m,
            rotation_matrix(pose.rotation_rad),
            MAX_TCP_SPEED_M_S,
            MAX_TCP_ROTATION_SPEED_RAD_S,
        )

    def rotate_wrist(self, angle_rad: float, speed_rad_s: float) -> None:
        self._record("rotate_wrist", angle_rad=angle_rad, speed_rad_s=speed_rad_s)
        if not math.isfinite(angle_rad):
            raise ValueError(f"rotate_wrist angle_rad must be finite, got {angle_rad}")
        speed = _positive("rotate_wrist speed_rad_s", speed_rad_s, MAX_TCP_ROTATION_SPEED_RAD_S)
        if self.protective_stop_active:
            return
        self._tcp.motion = RotateWrist(angle_rad, speed, WRIST_ACCEL_RAD_S2)

    def stop(self, decel_m_s2: float = 2.0) -> None:
        self._record("stop", decel_m_s2=decel_m_s2)
        decel_m_s2 = _positive("stop decel_m_s2", decel_m_s2, MAX_STOP_DECEL_M_S2)
        tcp = self._tcp
        if np.any(tcp.linear_m_s) or np.any(tcp.angular_rad_s):
            tcp.motion = Stopping(decel_m_s2)
        else:
            tcp.halt()

    # --- simulator side ----------------------------------------------------------------
    @property
    def moving(self) -> bool:
        return self._tcp.moving

    @property
    def position_m(self) -> np.ndarray:
        return self._tcp.position_m

    @property
    def rotation(self) -> np.ndarray:
        return self._tcp.rotation

    def pose(self) -> Pose:
        if not np.array_equal(self._tcp.rotation, self._rotation_of_rotvec):
            self._rotvec = rotation_vector(self._tcp.rotation)
            self._rotation_of_rotvec = self._tcp.rotation.copy()
        return Pose(tuple(self._tcp.position_m.tolist()), tuple(self._rotvec.tolist()))

    def enter_protective_stop(self) -> None:
        """Halt at once, as the UR controller does; motion commands are ignored after."""
        self.protective_stop_active = True
        self._tcp.halt()

    def drive(self, qpos: np.ndarray, qvel: np.ndarray, dt_s: float) -> None:
        """Prescribe one physics step: the pose now and the secant velocity to the next.

        `qpos` (7) and `qvel` (6) are the flange free joint's slices of mjData; the
        integrator then lands the flange on the trajectory's next pose.
        """
        tcp = self._tcp
        position_now, rotation_now = tcp.position_m, tcp.rotation
        tcp.advance(dt_s)
        qpos[:3] = position_now
        qpos[3:] = matrix_quat(rotation_now)
        qvel[:3] = (tcp.position_m - position_now) / dt_s
        qvel[3:] = rotation_vector(rotation_now.T @ tcp.rotation) / dt_s  # body frame

    def pin(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Hold the flange exactly at the current pose, at rest."""
        qpos[:3] = self._tcp.position_m
        qpos[3:] = matrix_quat(self._tcp.rotation)
        qvel[:] = 0.0

    def _record(self, call: str, **args: Any) -> None:
        self._log.record(self._clock.now_s(), "arm", call, args)


def _reachable(pose: Pose) -> np.ndarray:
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
