"""Moving a grasped object by rolling: a commanded object twist, and the same twist with the
contacts held at the rollers' centres from touch (paper, Fig. 3); what every object-motion
node shares (`ObjectMotion`, the felt contact's geometry). The screws are in `screwing`.

The nodes map a twist of the object in frame O (x the grasp axis towards finger A, y the
rollers' axes at pivot 0, z along the fingers) to pivot angles and roller velocities with
the run's contact-kinematics controller (`self.ctx.controllers["contact_kinematics"]`,
see `trrg_bt.plugins.controllers`; the built-in one is the paper's map in
`trrg_bt.hand_model.contact_kinematics`). `set_object_twist` is open loop: it knows the
object's half-width from the base joints only. `hold_contact_centred` adds the sensed
contact: the run's centring loop (a proportional-integral correction to the object's
velocity) moves it back towards the middle of both sensing patches, the gel's
indentation makes the half-width better known, and losing the contact on both rollers
(a drop) fails it. `hold_contact_centred` may also take the object's rotation from the
felt contacts' motion (`rotation_from: touch`, the paper's inference after Montana) and
hold its rate there.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, ClassVar

from py_trees.common import Status

from trrg_bt.hal.hand import HandState
from trrg_bt.hal.tactile_frame import TactileFrame, tactile_key
from trrg_bt.hand_model.contact_kinematics import (
    FingerContact,
    FingerTargets,
    ObjectTwist,
    roller_axis,
    surface_direction,
)
from trrg_bt.hand_model.limits import FINGERS, PIVOT_LIMIT_RAD
from trrg_bt.lazy_import import lazy_module
from trrg_bt.plugins.base import HAND_STATE, TimedAction, fresh_contact, hand_state, run_ends
from trrg_bt.plugins.controllers import (
    CENTRING_LOOP,
    CONTACT_KINEMATICS,
    CentringLoop,
    ContactKinematics,
    require_controllers,
)
from trrg_bt.tree.node import Port
from trrg_bt.tree.params import ParamValueError, param

np = lazy_module("numpy")

TACTILE_PORTS = {
    finger: Port(
        f"tactile_{finger}", f"latest TactileFrame of finger {finger}", tactile_key(finger)
    )
    for finger in FINGERS
}
CENTRE_CHOICES = ("both", "around", "along")
ROTATION_FROM_CHOICES = ("rigid", "touch")
TOUCH_ROTATION_FILTER_S = 0.3  # low-pass on the rotation felt from the contacts' motion
MAX_FRAME_GAP_S = 0.2  # frames further apart than this give no contact velocity
RATE_SCALE_RANGE = (0.5, 1.5)  # how far the rate loop may speed up or slow the rollers
MIN_HALF_WIDTH_M = 0.0005  # thinner than this the object is not between the rollers
MIN_SWING_COSINE = 0.5  # beyond a 60 deg swing the rollers barely turn the object


class ObjectMotion(TimedAction):
    """What the object-motion nodes share: the run's contact kinematics, the pivots they
    command, sending the controller's targets to both fingers, and the rollers stopped
    (locked) when they end."""

    uses_controllers: ClassVar[tuple[str, ...]] = (CONTACT_KINEMATICS,)
    kinematics: ContactKinematics
    pivot_commands_rad: dict[str, float]

    def setup(self, **kwargs: Any) -> None:
        """Find the controllers in `uses_controllers`; a missing one fails here, named."""
        super().setup(**kwargs)
        require_controllers(self, self.uses_controllers)
        assert self.ctx is not None
        self.kinematics = self.ctx.controllers[CONTACT_KINEMATICS]

    def start(self) -> None:
        state = hand_state(self)
        self.pivot_commands_rad = {f: state.fingers[f].pivot_rad for f in FINGERS}

    def send(self, targets: dict[str, FingerTargets]) -> None:
        """Each finger's pivot (turned on by its rate for one tick) and roller speed."""
        assert self.ctx is not None
        dt_s = 1.0 / self.ctx.rate_hz
        for finger, target in targets.items():
            pivot = target.pivot_rad + target.pivot_rate_rad_s * dt_s
            pivot = max(-PIVOT_LIMIT_RAD, min(PIVOT_LIMIT_RAD, pivot))
            self.pivot_commands_rad[finger] = pivot
            handle = self.ctx.hand.finger(finger)
            handle.command_pivot(pivot)
            handle.command_roller_velocity(target.roller_velocity_rad_s)

    def terminate(self, new_status: Status) -> None:
        if self.ctx is None or not run_ends(self, new_status):
            return
        for finger in FINGERS:
            self.ctx.hand.finger(finger).command_roller_velocity(0.0)


class SetObjectTwist(ObjectMotion):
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

    def update(self) -> Status:
        state = hand_state(self)
        status = self.observe(state)
        if status is not None:
            return status
        twist = self.object_twist(state)
        try:
            targets = self.kinematics.finger_commands(
                twist, self.contacts(state), self.pivot_commands_rad
            )
        except ValueError as error:
            self.feedback_message = f"cannot roll the object that way: {error}"
            return Status.FAILURE
        self.send(targets)
        p = self.params
        if p.duration_s is not None and self.timed_out(p.duration_s):
            self.feedback_message = self.finished_message()
            return Status.SUCCESS
        self.feedback_message = self.describe(targets)
        return Status.RUNNING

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
        return base_joint_half_width_m(state)

    def contacts(self, state: HandState) -> dict[str, FingerContact]:
        d_m = self.half_width_m(state)
        return {finger: FingerContact(d_m) for finger in FINGERS}

    def finished_message(self) -> str:
        return f"rolled the object for {self.params.duration_s:g} s"

    def describe(self, targets) -> str:
        rollers = ", ".join(
            f"{f} {t.roller_velocity_rad_s:+.2f} rad/s at {math.degrees(t.pivot_rad):+.1f} deg"
            for f, t in sorted(targets.items())
        )
        return f"rolling: {rollers}"


class HoldContactCentred(SetObjectTwist):
    """Roll at a twist, moving the object so both felt contacts stay mid-patch; FAILURE if lost."""

    type_name = "hold_contact_centred"
    uses_controllers = (CONTACT_KINEMATICS, CENTRING_LOOP)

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
        swing_compensation: bool = param(
            "for a long object (a pen) whose felt long axis has swung off the rollers' axes by"
            " an angle a about the grasp axis: roll 1/cos(a) faster (the rollers then move"
            " its surface slower by cos(a)), so it still turns at the commanded rate",
            False,
        )
        swing_cosine_exponent: float = param(
            "with swing_compensation: roll 1/cos(a)^exponent faster. 1 is the free pen's"
            " kinematics; a pen that slips round as well as along the rollers once swung"
            " (the simulated pen: docs/results_notes.md) needs more",
            1.0,
            range=(1.0, 4.0),
        )
        swing_median_s: float = param(
            "with swing_compensation: compensate the median of the swings felt over this"
            " long, not the last one (a frame of a bouncing pen can read its axis 60 deg off"
            " for 30 ms, and 1/cos^2 of that runs the rollers 4x for as long); 0: the last",
            0.2,
            range=(0.0, 2.0),
        )
        rotation_from: str = param(
            "what the object's rotation is taken from: 'rigid', the no-slip map with the"
            " contacts fixed mid-roller (the rollers' speed for the rate, open loop on it);"
            " 'touch', the rotation inferred from the felt contacts' motion on the patches"
            " (the paper's inference after Montana), which a rate loop holds at the command",
            "rigid",
            choices=ROTATION_FROM_CHOICES,
        )
        rate_gain_1_s: float = param(
            "rotation_from 'touch': how fast the rollers' speed is trimmed per unit of"
            " relative rate error (integral gain)",
            0.5,
            range=(0.0, 10.0),
        )
        rolling_on_pressed_gel: bool = param(
            "roll on the pressed gel's radius: the rollers' rolling radius less the gel's"
            " felt indentation (the pressed surface turns that much nearer the roller's"
            " axis, so the nominal radius rolls the object slow by the indentation over"
            " the radius, 1-2 % at a few newtons)",
            False,
        )

    inputs = (HAND_STATE, TACTILE_PORTS["A"], TACTILE_PORTS["B"])
    outputs = (
        Port(
            "object_axis_rad",
            "the felt long axis's angle about the grasp axis from frame O's y (rad)",
            "/object/axis_rad",
        ),
    )
    centring: CentringLoop
    axis_angle_rad: float  # the felt long axis about frame O's x, from its y
    swing_rad: float  # ... and from the rollers' axes
    recent_swings: deque[tuple[float, float]]  # (time s, swing rad) over swing_median_s
    compensated_swing_rad: float  # their median: the swing the rollers compensate
    last_contact_s: float
    indentation_m: float
    felt_rotation: FeltRotation
    felt_rotation_rad_s: np.ndarray | None  # from the contacts' motion, low-passed
    rate_scale: float  # the rate loop's factor on the commanded rotation

    def start(self) -> None:
        super().start()
        p = self.params
        assert self.ctx is not None
        self.centring = self.ctx.controllers[CENTRING_LOOP](
            p.gain_1_s, p.integral_gain_1_s2, p.max_correction_m_s
        )
        self.indentation_m = 0.0
        self.axis_angle_rad = 0.0
        self.swing_rad = 0.0
        self.recent_swings = deque()
        self.compensated_swing_rad = 0.0
        self.last_contact_s = self.elapsed_s()
        self.felt_rotation = FeltRotation()
        self.felt_rotation_rad_s = None
        self.rate_scale = 1.0

    def observe(self, state: HandState) -> Status | None:
        p = self.params
        frames = felt_frames(self)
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
        assert self.ctx is not None
        self.centring.feel(offset, 1.0 / self.ctx.rate_hz)
        depths = [felt_indentation_m(frame) for frame in frames.values()]
        self.indentation_m = float(np.mean(depths))
        angles = [
            felt_axis_angle_rad(f, frame, state.fingers[f].pivot_rad) for f, frame in frames.items()
        ]
        self.axis_angle_rad = float(np.mean(angles))
        swings = [
            _folded(
                _mirrored_axis_angle_rad(f, frame, state.fingers[f].pivot_rad)
                - _roller_axis_angle_rad(f, state.fingers[f].pivot_rad)
            )
            for f, frame in frames.items()
        ]
        self.swing_rad = float(np.mean(swings))
        if p.swing_compensation:
            self.compensated_swing_rad = self.median_swing_rad(now_s)
        self.write("object_axis_rad", self.axis_angle_rad)
        if p.rotation_from == "touch":
            self.feel_rotation(state, frames)
            self.trim_rate()
        return None

    def median_swing_rad(self, now_s: float) -> float:
        """The median of the swings felt over the last `swing_median_s` (this one too)."""
        self.recent_swings.append((now_s, self.swing_rad))
        while self.recent_swings[0][0] < now_s - self.params.swing_median_s:
            self.recent_swings.popleft()
        return float(np.median([swing for _, swing in self.recent_swings]))

    def feel_rotation(self, state: HandState, frames: dict[str, TactileFrame]) -> None:
        """The object's rotation from the contacts' motion (its curvature: flat along the
        roller, a circle of the half-width round it, as for a pen or a disc's rim)."""
        curvature_1_m = np.diag([0.0, 1.0 / self.half_width_m(state)])
        self.felt_rotation.feel(self.kinematics, state, frames, curvature_1_m)
        self.felt_rotation_rad_s = self.felt_rotation.rotation_rad_s

    def trim_rate(self) -> None:
        """Integrate the relative rate error (commanded against felt, along the commanded
        axis) into the factor on the commanded rotation."""
        command = np.array(self.params.rotation_rad_s, float)
        rate_rad_s = float(np.linalg.norm(command))
        if self.felt_rotation_rad_s is None or rate_rad_s == 0.0:
            return
        felt_rad_s = float(self.felt_rotation_rad_s @ command) / rate_rad_s
        assert self.ctx is not None
        error = (rate_rad_s - felt_rad_s) / rate_rad_s
        self.rate_scale += self.params.rate_gain_1_s * error / self.ctx.rate_hz
        self.rate_scale = min(RATE_SCALE_RANGE[1], max(RATE_SCALE_RANGE[0], self.rate_scale))

    def object_twist(self, state: HandState) -> ObjectTwist:
        p = self.params
        linear = np.array(p.translation_m_s, float)
        linear[1:] += self.centring.correction_m_s()
        angular = np.array(p.rotation_rad_s, float) * self.rate_scale
        if p.swing_compensation:
            cosine = max(MIN_SWING_COSINE, math.cos(self.compensated_swing_rad))
            angular[1] /= cosine**p.swing_cosine_exponent
        return ObjectTwist(tuple(angular), tuple(linear))

    def contacts(self, state: HandState) -> dict[str, FingerContact]:
        """Both contacts at the half-width, and with the gel's indentation if asked."""
        d_m = self.half_width_m(state)
        depth_m = self.indentation_m if self.params.rolling_on_pressed_gel else 0.0
        return {finger: FingerContact(d_m, indentation_m=depth_m) for finger in FINGERS}

    def half_width_m(self, state: HandState) -> float:
        """The base joints' half-width plus the gel's sensed indentation."""
        return super().half_width_m(state) + self.indentation_m

    def finished_message(self) -> str:
        """With the felt long axis (a pen's, from the contact's principal axis) and, from
        touch, the felt rotation and the rate loop's factor."""
        message = (
            f"{super().finished_message()}; its long axis at"
            f" {math.degrees(self.axis_angle_rad):+.1f} deg from the rollers' axes at pivot 0"
        )
        if self.felt_rotation_rad_s is not None:
            felt = ", ".join(f"{w:+.2f}" for w in self.felt_rotation_rad_s)
            message += f"; felt rotation ({felt}) rad/s, rollers x{self.rate_scale:.2f}"
        return message

    def describe(self, targets) -> str:
        offset_mm = self.centring.offset_m * 1000
        return (
            f"{super().describe(targets)}; contact off centre by"
            f" ({offset_mm[0]:+.1f}, {offset_mm[1]:+.1f}) mm (y, z); long axis at"
            f" {math.degrees(self.axis_angle_rad):+.1f} deg"
        )


class FeltRotation:
    """The object's rotation felt from each new frame's contact motion since the last one
    (`ContactKinematics.object_rotation`, the paper's inference), averaged over the fingers
    and low-passed over `TOUCH_ROTATION_FILTER_S`; None until two frames of one contact."""

    def __init__(self) -> None:
        self.rotation_rad_s: np.ndarray | None = None
        self.previous: dict[str, tuple[int, float, tuple[float, float]]] = {}

    def feel(
        self,
        kinematics: ContactKinematics,
        state: HandState,
        frames: dict[str, TactileFrame],
        object_curvature_1_m: float | np.ndarray,
    ) -> None:
        for finger in set(self.previous) - set(frames):
            del self.previous[finger]  # a contact lost starts afresh
        estimates, gaps_s = [], []
        for finger, frame in frames.items():
            previous = self.previous.get(finger)
            uv = frame.contact_centroid_uv
            self.previous[finger] = (frame.sequence, frame.capture_time_s, uv)
            if previous is None or previous[0] == frame.sequence:
                continue
            gap_s = frame.capture_time_s - previous[1]
            if not 0.0 < gap_s <= MAX_FRAME_GAP_S:
                continue
            rate = (np.asarray(uv) - np.asarray(previous[2])) / gap_s
            finger_state = state.fingers[finger]
            estimates.append(
                kinematics.object_rotation(
                    finger,
                    finger_state.pivot_rad,
                    uv,
                    rate,
                    finger_state.roller_velocity_rad_s,
                    object_curvature_1_m,
                )
            )
            gaps_s.append(gap_s)
        if not estimates:
            return
        felt = np.mean(estimates, axis=0)
        if self.rotation_rad_s is None:
            self.rotation_rad_s = felt
            return
        gap_s = float(np.mean(gaps_s))
        share = gap_s / (TOUCH_ROTATION_FILTER_S + gap_s)
        self.rotation_rad_s = self.rotation_rad_s + share * (felt - self.rotation_rad_s)


def felt_frames(node: TimedAction) -> dict[str, TactileFrame]:
    """This tick's frames, per finger, that report a contact and can be trusted."""
    frames = {finger: node.read(port.name) for finger, port in TACTILE_PORTS.items()}
    return {finger: frame for finger, frame in frames.items() if fresh_contact(frame)}


def base_joint_half_width_m(state: HandState) -> float:
    """The object's half-width as the base joints measure it."""
    fingers = state.fingers
    return max(MIN_HALF_WIDTH_M, (fingers["A"].grip_position_m + fingers["B"].grip_position_m) / 2)


def contact_offset_m(finger: str, frame: TactileFrame, pivot_rad: float, centre: str) -> np.ndarray:
    """Where the sensed contact is, from the patch centre, in frame O's (y, z) plane (m)."""
    along_mm, around_mm = frame.contact_centroid_mm
    if centre == "around":
        along_mm = 0.0
    elif centre == "along":
        around_mm = 0.0
    return patch_vector_o(finger, pivot_rad, along_mm, around_mm)[1:] / 1000.0


def patch_vector_o(finger: str, pivot_rad: float, along: float, around: float) -> np.ndarray:
    """A vector on finger's sensing patch (its x and y components) in frame O.

    The patch's x runs along the roller's positive axis, its y against the way a positive
    roller velocity moves the surface, both fixed to the stator.
    """
    return along * roller_axis(finger, pivot_rad) - around * surface_direction(finger, pivot_rad)


def felt_axis_angle_rad(finger: str, frame: TactileFrame, pivot_rad: float) -> float:
    """The contact's principal axis as an angle about frame O's x from its y (rad, within
    +-90 deg): for a pen, the angle of its long axis in the plane between the rollers.

    `TactileFrame.contact_axes` rows are already the patch's (x, y) components (along,
    around): the perception pipeline turns the image's rows round.
    """
    along, around = (float(c) for c in frame.contact_axes[0])
    line = patch_vector_o(finger, pivot_rad, along, around)
    return _folded(math.atan2(line[2], line[1]))


def _mirrored_axis_angle_rad(finger: str, frame: TactileFrame, pivot_rad: float) -> float:
    """`felt_axis_angle_rad` mirrored across the roller's axis. The swing compensation
    uses only the cosine of the felt axis's angle from the roller's axis, which the
    mirroring leaves alone; it is computed this way so that the recorded runs
    (tests/test_trajectory_digest.py) stay bit for bit as they were."""
    along, around = float(frame.contact_axes[0][0]), -float(frame.contact_axes[0][1])
    line = patch_vector_o(finger, pivot_rad, along, around)
    return _folded(math.atan2(line[2], line[1]))


def _roller_axis_angle_rad(finger: str, pivot_rad: float) -> float:
    """The roller's axis as an angle about frame O's x from its y, within +-90 deg."""
    axis = roller_axis(finger, pivot_rad)
    return _folded(math.atan2(axis[2], axis[1]))


def _folded(angle_rad: float) -> float:
    """An undirected line's angle, within [-90, 90) deg."""
    return (angle_rad + math.pi / 2) % math.pi - math.pi / 2


def felt_indentation_m(frame: TactileFrame) -> float:
    """How deep the object presses into the gel (the depth image's maximum)."""
    if frame.depth_mm is None or frame.depth_mm.size == 0:
        return 0.0
    return float(np.max(frame.depth_mm)) / 1000.0
