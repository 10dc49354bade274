"""Arm motions: straight TCP moves and wrist turns, finished when the arm has stopped there,
and keeping one roller in place while the grip closes or opens.

The HAL starts a motion and returns; these nodes watch `/arm/state` until the arm stands
still at the target, and stop the arm if they are interrupted or give up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from py_trees.common import Status

from trrg_bt.hal.arm import Pose
from trrg_bt.hand_model.limits import (
    FINGERS,
    MAX_TCP_ACCEL_M_S2,
    MAX_TCP_ROTATION_SPEED_RAD_S,
    MAX_TCP_SPEED_M_S,
)
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.lazy_import import lazy_module
from trrg_bt.plugins.base import (
    ARM_STATE,
    HAND_STATE,
    SINGLE_FINGER_CHOICES,
    TimedAction,
    arm_state,
    hand_state,
    run_ends,
)
from trrg_bt.tree.params import ParamValueError, param

np = lazy_module("numpy")

MAX_OFFSET_M = 1.0  # about the UR5e's reach


def rotation_between_rad(a: Pose, b: Pose) -> float:
    """The angle of the rotation that takes `a`'s orientation to `b`'s, in [0, pi]."""
    relative = rotation_matrix(a.rotation_rad).T @ rotation_matrix(b.rotation_rad)
    cosine = (float(np.trace(relative)) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, cosine)))


def distance_m(a: Pose, b: Pose) -> float:
    """Straight-line distance between two TCP positions."""
    return math.dist(a.position_m, b.position_m)


class MoveLinear(TimedAction):
    """Move the TCP in a straight line to an absolute pose or by a relative offset_m."""

    type_name = "move_linear"

    @dataclass(frozen=True)
    class Params:
        pose: tuple[float, float, float, float, float, float] | None = param(
            "absolute target: x y z in m, rx ry rz rotation vector in rad (base frame)", None
        )
        offset_m: tuple[float, float, float] | None = param(
            "relative target: x y z from where the TCP starts (base frame), orientation kept",
            None,
            range=(-MAX_OFFSET_M, MAX_OFFSET_M),
        )
        speed_m_s: float = param("TCP speed", 0.1, range=(0.001, MAX_TCP_SPEED_M_S))
        accel_m_s2: float = param("TCP acceleration", 0.5, range=(0.01, MAX_TCP_ACCEL_M_S2))
        position_tolerance_m: float = param(
            "how close to the target position counts as there", 0.001, range=(0.0, None)
        )
        rotation_tolerance_rad: float = param(
            "how close to the target orientation counts as there", 0.01, range=(0.0, None)
        )
        timeout_s: float = param(
            "run time allowed to arrive before FAILURE (the arm is then stopped)",
            10.0,
            range=(0.0, None),
        )

        def __post_init__(self) -> None:
            if (self.pose is None) == (self.offset_m is None):
                raise ParamValueError("give exactly one of pose (absolute) or offset_m (relative)")

    inputs = (ARM_STATE,)
    target: Pose  # fixed when the node starts

    def start(self) -> None:
        assert self.ctx is not None
        p = self.params
        if p.pose is not None:
            self.target = Pose.from_list(p.pose)
        else:
            here = arm_state(self).tcp_pose
            position = tuple(h + d for h, d in zip(here.position_m, p.offset_m, strict=True))
            self.target = Pose(position, here.rotation_rad)  # type: ignore[arg-type]
        self.ctx.arm.move_linear(self.target, p.speed_m_s, p.accel_m_s2)

    def update(self) -> Status:
        p = self.params
        state = arm_state(self)
        if state.protective_stop:
            self.feedback_message = "the arm went into a protective stop"
            return Status.FAILURE
        gap_m = distance_m(state.tcp_pose, self.target)
        gap_rad = rotation_between_rad(state.tcp_pose, self.target)
        arrived = gap_m <= p.position_tolerance_m and gap_rad <= p.rotation_tolerance_rad
        if arrived and not state.moving:
            return self.reached(f"at {_pose_text(self.target)}")
        where = f"{gap_m * 1000:.1f} mm and {gap_rad:.3f} rad from {_pose_text(self.target)}"
        still = "still moving" if state.moving else "stopped"
        return self.not_yet(
            p.timeout_s, f"moving, {where}", f"arm {still} {where} after {p.timeout_s:g} s"
        )

    def terminate(self, new_status: Status) -> None:
        if self.ctx is not None and new_status != Status.SUCCESS and run_ends(self, new_status):
            self.ctx.arm.stop()


class RotateWrist(TimedAction):
    """Turn the last wrist joint by angle_rad relative to where it is."""

    type_name = "rotate_wrist"

    @dataclass(frozen=True)
    class Params:
        angle_rad: float = param(
            "turn relative to the current wrist angle", range=(-2 * math.pi, 2 * math.pi)
        )
        speed_rad_s: float = param(
            "wrist joint speed", 0.5, range=(0.01, MAX_TCP_ROTATION_SPEED_RAD_S)
        )
        tolerance_rad: float = param(
            "how close to the turned orientation counts as there", 0.01, range=(0.0, None)
        )
        timeout_s: float = param(
            "run time allowed to finish the turn before FAILURE (the arm is then stopped)",
            10.0,
            range=(0.0, None),
        )

    inputs = (ARM_STATE,)
    start_pose: Pose  # where the TCP was when the node started
    seen_moving: bool

    def start(self) -> None:
        assert self.ctx is not None
        self.start_pose = arm_state(self).tcp_pose
        self.seen_moving = False
        self.ctx.arm.rotate_wrist(self.params.angle_rad, self.params.speed_rad_s)

    def expected_turn_rad(self) -> float:
        """The orientation change angle_rad leaves, folded into [0, pi] as a rotation angle."""
        folded = math.fmod(abs(self.params.angle_rad), 2 * math.pi)
        return min(folded, 2 * math.pi - folded)

    def update(self) -> Status:
        p = self.params
        state = arm_state(self)
        if state.protective_stop:
            self.feedback_message = "the arm went into a protective stop"
            return Status.FAILURE
        self.seen_moving = self.seen_moving or state.moving
        turned_rad = rotation_between_rad(self.start_pose, state.tcp_pose)
        expected_rad = self.expected_turn_rad()
        # A full turn ends where it began: only having moved tells it apart from not starting.
        needs_motion = abs(p.angle_rad) > p.tolerance_rad and expected_rad <= p.tolerance_rad
        done = (
            abs(turned_rad - expected_rad) <= p.tolerance_rad
            and not state.moving
            and (self.seen_moving or not needs_motion)
        )
        if done:
            return self.reached(f"wrist turned {p.angle_rad:.3f} rad")
        where = f"orientation changed {turned_rad:.3f} rad of {expected_rad:.3f} rad"
        return self.not_yet(
            p.timeout_s,
            f"turning wrist: {where}",
            f"wrist turn unfinished after {p.timeout_s:g} s: {where}",
        )

    def terminate(self, new_status: Status) -> None:
        if self.ctx is not None and new_status != Status.SUCCESS and run_ends(self, new_status):
            self.ctx.arm.stop()


def _pose_text(pose: Pose) -> str:
    x, y, z = (f"{v:.3f}" for v in pose.position_m)
    rx, ry, rz = (f"{v:.3f}" for v in pose.rotation_rad)
    return f"({x}, {y}, {z}) m, ({rx}, {ry}, {rz}) rad"


class KeepRollerInPlace(TimedAction):
    """Move the arm along the grasp axis so finger's roller stays where it was; RUNNING."""

    # The base joints close both fingers towards the hand's mid-plane, so when what is
    # pinched thins (cards slide out from under the top one) the pinch drifts towards it.
    # Following the finger's grip position with the arm keeps that finger's roller, and
    # the face of the object against it, still in the world while the other finger closes.
    # The tool frame's x is the grasp axis, finger A on +x and B on -x.
    type_name = "keep_roller_in_place"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("whose roller to keep in place", "B", choices=SINGLE_FINGER_CHOICES)
        gain_1_s: float = param(
            "arm speed per metre the roller is off its place", 30.0, range=(0.0, 200.0)
        )
        max_speed_m_s: float = param(
            "fastest the arm moves to follow", 0.02, range=(0.0, MAX_TCP_SPEED_M_S)
        )
        accel_m_s2: float = param("TCP acceleration", 1.0, range=(0.01, MAX_TCP_ACCEL_M_S2))

    inputs = (HAND_STATE, ARM_STATE)
    place_m: np.ndarray  # the roller surface's position in the base frame at the start

    def start(self) -> None:
        tcp = arm_state(self).tcp_pose
        self.place_m = self._roller_surface_m(tcp, _grasp_axis(tcp))

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        state = arm_state(self)
        if state.protective_stop:
            self.feedback_message = "the arm went into a protective stop"
            return Status.FAILURE
        axis = _grasp_axis(state.tcp_pose)
        off_m = float((self._roller_surface_m(state.tcp_pose, axis) - self.place_m) @ axis)
        speed_m_s = float(np.clip(-p.gain_1_s * off_m, -p.max_speed_m_s, p.max_speed_m_s))
        self.ctx.arm.speed_linear((*(speed_m_s * axis), 0.0, 0.0, 0.0), p.accel_m_s2)
        self.feedback_message = (
            f"finger {p.finger}'s roller {off_m * 1000:+.2f} mm off its place along the grasp"
            f" axis, arm at {speed_m_s * 1000:+.1f} mm/s"
        )
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.ctx is not None and run_ends(self, new_status):
            self.ctx.arm.stop()

    def _roller_surface_m(self, tcp: Pose, axis: np.ndarray) -> np.ndarray:
        """Where the finger's roller surface is on the grasp axis, in the base frame."""
        grip_m = hand_state(self).fingers[self.params.finger].grip_position_m
        side = 1.0 if self.params.finger == FINGERS[0] else -1.0
        return np.asarray(tcp.position_m) + side * grip_m * axis


def _grasp_axis(tcp: Pose) -> np.ndarray:
    """The grasp axis (tool x, towards finger A) in the base frame."""
    return rotation_matrix(tcp.rotation_rad)[:, 0]
