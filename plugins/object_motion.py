"""Moving a grasped object by rolling: a commanded object twist, and the same twist with the
contacts held at the rollers' centres from touch (paper, Fig. 3 and Fig. 6B).

Both nodes map a twist of the object in frame O (x the grasp axis towards finger A, y the
rollers' axes at pivot 0, z along the fingers) to pivot angles and roller velocities with
the contact-kinematics controller (`trrg_bt.contact_kinematics`). `set_object_twist` is
open loop: it knows the object's half-width from the base joints only. `hold_contact_centred`
adds the sensed contact: a proportional-integral correction to the object's velocity
moves it back towards the middle of both sensing patches, the gel's indentation makes
the half-width better known, and losing the contact on both rollers (a drop) fails it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from py_trees.common import Status

from trrg_bt.contact_kinematics import (
    FingerContact,
    ObjectTwist,
    finger_commands,
    roller_axis,
    surface_direction,
)
from trrg_bt.hal import FINGERS, PIVOT_LIMIT_RAD, HandState
from trrg_bt.node import Port
from trrg_bt.params import ParamValueError, param
from trrg_bt.tactile import TactileFrame, tactile_key

from .base import HAND_STATE, TimedAction, hand_state, run_ends

TACTILE_PORTS = {
    finger: Port(
        f"tactile_{finger}", f"latest TactileFrame of finger {finger}", tactile_key(finger)
    )
    for finger in FINGERS
}
CENTRE_CHOICES = ("both", "around", "along")
MIN_HALF_WIDTH_M = 0.0005  # thinner than this the object is not between the rollers


class SetObjectTwist(TimedAction):
    """Roll the grasped object at a twist (rotation and translation in frame O), open loop."""

    type_name = "set_object_twist"

    @dataclass(frozen=True)
    class Params:
        rotation_rad_s: tuple[float, float, float] = param(
            "object rotation about x, y, z of frame O (y: the pen spin of Fig. 3D)", (0.0, 0.0, 0.0)
        )
        translation_m_s: tuple[float, float, float] = param(
            "object velocity along y and z of frame O (x must be 0: along the grasp axis,"
            " move the arm)",
            (0.0, 0.0, 0.0),
        )
        duration_s: float | None = param(
            "SUCCESS after this run time (null: run until stopped)", None, range=(0.0, None)
        )

        def __post_init__(self) -> None:
            if self.translation_m_s[0] != 0.0:
                raise ParamValueError(
                    "translation_m_s along x (the grasp axis) is not a rolling motion:"
                    " move the arm (move_linear) to carry the object along it"
                )

    inputs: tuple[Port, ...] = (HAND_STATE,)
    pivot_commands_rad: dict[str, float]

    def start(self) -> None:
        state = hand_state(self)
        self.pivot_commands_rad = {f: state.fingers[f].pivot_rad for f in FINGERS}

    def update(self) -> Status:
        state = hand_state(self)
        status = self.observe(state)
        if status is not None:
            return status
        twist = self.object_twist(state)
        try:
            targets = finger_commands(twist, self.contacts(state), self.pivot_commands_rad)
        except ValueError as error:
            self.feedback_message = f"cannot roll the object that way: {error}"
            return Status.FAILURE
        assert self.ctx is not None
        dt_s = 1.0 / self.ctx.rate_hz
        for finger, target in targets.items():
            pivot = target.pivot_rad + target.pivot_rate_rad_s * dt_s
            pivot = max(-PIVOT_LIMIT_RAD, min(PIVOT_LIMIT_RAD, pivot))
            self.pivot_commands_rad[finger] = pivot
            handle = self.ctx.hand.finger(finger)
            handle.command_pivot(pivot)
            handle.command_roller_velocity(target.roller_velocity_rad_s)
        p = self.params
        if p.duration_s is not None and self.timed_out(p.duration_s):
            self.feedback_message = f"rolled the object for {p.duration_s:g} s"
            return Status.SUCCESS
        self.feedback_message = self.describe(targets)
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.ctx is None or not run_ends(self, new_status):
            return
        for finger in FINGERS:
            self.ctx.hand.finger(finger).command_roller_velocity(0.0)

    # --- what the closed-loop variant refines ------------------------------------------
    def observe(self, state: HandState) -> Status | None:
        """Read this tick's senses; a status ends the node (the open-loop node has none)."""
        return None

    def object_twist(self, state: HandState) -> ObjectTwist:
        p = self.params
        return ObjectTwist(p.rotation_rad_s, p.translation_m_s)

    def half_width_m(self, state: HandState) -> float:
        """The object's half-width at the contacts: the base joints put the roller surfaces
        this far from the hand's mid-plane on average."""
        fingers = state.fingers
        return max(
            MIN_HALF_WIDTH_M, (fingers["A"].grip_position_m + fingers["B"].grip_position_m) / 2
        )

    def contacts(self, state: HandState) -> dict[str, FingerContact]:
        d_m = self.half_width_m(state)
        return {finger: FingerContact(d_m) for finger in FINGERS}

    def describe(self, targets) -> str:
        rollers = ", ".join(
            f"{f} {t.roller_velocity_rad_s:+.2f} rad/s at {math.degrees(t.pivot_rad):+.1f} deg"
            for f, t in sorted(targets.items())
        )
        return f"rolling: {rollers}"


class HoldContactCentred(SetObjectTwist):
    """Roll at a twist, moving the object so both felt contacts stay mid-patch; FAILURE if lost."""

    type_name = "hold_contact_centred"

    @dataclass(frozen=True)
    class Params(SetObjectTwist.Params):
        centre: str = param(
            "which offsets to correct: around the rollers, along them, or both (a pen longer"
            " than the roller is felt along its whole length: only 'around' means anything)",
            "both",
            choices=CENTRE_CHOICES,
        )
        gain_1_s: float = param(
            "correcting velocity per metre of offset (proportional gain)", 4.0, range=(0.0, 50.0)
        )
        integral_gain_1_s2: float = param(
            "correcting velocity per metre-second of offset (integral gain: holds against a"
            " steady pull such as gravity)",
            4.0,
            range=(0.0, 100.0),
        )
        max_correction_m_s: float = param("largest correcting velocity", 0.01, range=(0.0, 0.1))
        deadband_mm: float = param(
            "offsets smaller than this are left alone", 0.2, range=(0.0, 10.0)
        )
        lost_after_s: float = param(
            "FAILURE when neither roller has felt contact for this long", 0.3, range=(0.0, None)
        )

    inputs = (HAND_STATE, TACTILE_PORTS["A"], TACTILE_PORTS["B"])
    outputs = (
        Port(
            "object_axis_rad",
            "the felt long axis's angle about the grasp axis from frame O's y (rad)",
            "/object/axis_rad",
        ),
    )
    offset_integral_m_s: np.ndarray
    axis_angle_rad: float
    last_contact_s: float
    offset_m: np.ndarray  # the latest sensed offset (y, z in frame O), for feedback
    indentation_m: float

    def start(self) -> None:
        super().start()
        self.offset_integral_m_s = np.zeros(2)
        self.offset_m = np.zeros(2)
        self.indentation_m = 0.0
        self.axis_angle_rad = 0.0
        self.last_contact_s = self.elapsed_s()

    def frames(self) -> dict[str, TactileFrame]:
        """This tick's frames that report a contact and can be trusted."""
        frames = {}
        for finger, port in TACTILE_PORTS.items():
            frame: TactileFrame | None = self.read(port.name)
            if frame is not None and frame.contact and not frame.quality.stale:
                frames[finger] = frame
        return frames

    def observe(self, state: HandState) -> Status | None:
        p = self.params
        frames = self.frames()
        now_s = self.elapsed_s()
        if not frames:
            if now_s - self.last_contact_s >= p.lost_after_s:
                self.feedback_message = (
                    f"lost the object: no contact on either roller for {p.lost_after_s:g} s"
                )
                return Status.FAILURE
            return None
        self.last_contact_s = now_s
        offsets = [
            contact_offset_m(f, frame, state.fingers[f].pivot_rad, p.centre)
            for f, frame in frames.items()
        ]
        offset = np.mean(offsets, axis=0)
        offset[np.abs(offset) < p.deadband_mm / 1000] = 0.0
        self.offset_m = offset
        assert self.ctx is not None
        dt_s = 1.0 / self.ctx.rate_hz
        limit = p.max_correction_m_s / max(p.integral_gain_1_s2, 1e-9)
        self.offset_integral_m_s = np.clip(self.offset_integral_m_s + offset * dt_s, -limit, limit)
        depths = [_indentation_m(frame) for frame in frames.values()]
        self.indentation_m = float(np.mean(depths))
        angles = [
            felt_axis_angle_rad(f, frame, state.fingers[f].pivot_rad) for f, frame in frames.items()
        ]
        self.axis_angle_rad = float(np.mean(angles))
        self.write("object_axis_rad", self.axis_angle_rad)
        return None

    def object_twist(self, state: HandState) -> ObjectTwist:
        p = self.params
        correction = -(p.gain_1_s * self.offset_m + p.integral_gain_1_s2 * self.offset_integral_m_s)
        speed = float(np.hypot(*correction))
        if speed > p.max_correction_m_s:
            correction *= p.max_correction_m_s / speed
        linear = np.array(p.translation_m_s, float)
        linear[1:] += correction
        return ObjectTwist(p.rotation_rad_s, tuple(linear))

    def half_width_m(self, state: HandState) -> float:
        """The base joints' half-width plus the gel's sensed indentation."""
        return super().half_width_m(state) + self.indentation_m

    def describe(self, targets) -> str:
        offset_mm = self.offset_m * 1000
        return (
            f"{super().describe(targets)}; contact off centre by"
            f" ({offset_mm[0]:+.1f}, {offset_mm[1]:+.1f}) mm (y, z); long axis at"
            f" {math.degrees(self.axis_angle_rad):+.1f} deg"
        )


def contact_offset_m(finger: str, frame: TactileFrame, pivot_rad: float, centre: str) -> np.ndarray:
    """Where the sensed contact is, from the patch centre, in frame O's (y, z) plane (m).

    The frame's x runs along the roller's positive rolling axis, its y against the way a
    positive roller velocity moves the surface, both on the stator-fixed patch.
    """
    along_mm, around_mm = frame.contact_centroid_mm
    if centre == "around":
        along_mm = 0.0
    elif centre == "along":
        around_mm = 0.0
    offset = (
        along_mm * roller_axis(finger, pivot_rad) - around_mm * surface_direction(finger, pivot_rad)
    ) / 1000.0
    return offset[1:]


def felt_axis_angle_rad(finger: str, frame: TactileFrame, pivot_rad: float) -> float:
    """The contact's principal axis as an angle about frame O's x from its y (rad, within
    +-90 deg): for a pen, the angle of its long axis in the plane between the rollers."""
    d_col, d_row = frame.contact_axes[0]
    along, around = float(d_col), -float(d_row)  # image rows run against `around`
    line = along * roller_axis(finger, pivot_rad) - around * surface_direction(finger, pivot_rad)
    angle = math.atan2(line[2], line[1])
    if angle > math.pi / 2:
        angle -= math.pi
    elif angle <= -math.pi / 2:
        angle += math.pi
    return angle


def _indentation_m(frame: TactileFrame) -> float:
    """How deep the object presses into the gel (the depth image's maximum)."""
    if frame.depth_mm is None or frame.depth_mm.size == 0:
        return 0.0
    return float(np.max(frame.depth_mm)) / 1000.0
