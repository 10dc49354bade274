"""Tracing a pinched cable along its length (paper, Fig. 5D), towards or away from its anchor.

The arm carries the hand along the line the rollers feed on while the rollers feed the
cable through at the same speed the other way, so the cable itself stays where it is.
Two loops close on touch, each of which can be turned off for the paper's open-loop
comparisons:

- centring: gravity and the cable's bends walk the contact along the rollers' axes; the
  pivots steer the feed so it walks back to the middle, by the run's `centring_loop`
  controller as in `hold_contact_centred`.
- tension: the felt shear along the cable is its pull towards the anchor. Feeding more
  cable into the span than the hand's travel takes up slackens it, less pulls it taut;
  a proportional-integral trim of the feed holds the felt pull at a target.

The gel's shear reading on a thin indented line carries a bias from the indentation
itself, so the pull is measured from a tare: the shear felt, holding still, as the first
trace on a grasp begins (the cable then hangs loose). It is kept on the blackboard for
the traces after it; `retare` takes a new one (after a new grasp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from py_trees.common import Status

from trrg_bt.hal.hand import HandState
from trrg_bt.hal.tactile_frame import TactileFrame
from trrg_bt.hand_model.contact_kinematics import FingerContact, ObjectTwist, surface_direction
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.lazy_import import lazy_module
from trrg_bt.plugins.base import ARM_STATE, HAND_STATE, arm_state, hand_state, run_ends
from trrg_bt.plugins.controllers import CENTRING_LOOP, CONTACT_KINEMATICS, CentringLoop
from trrg_bt.plugins.object_motion import (
    TACTILE_PORTS,
    ObjectMotion,
    base_joint_half_width_m,
    contact_offset_m,
    felt_frames,
    patch_vector_o,
)
from trrg_bt.tree.node import Port
from trrg_bt.tree.params import ParamValueError, param

np = lazy_module("numpy")

ANCHOR_SIDES = ("ahead", "behind")
MIN_FEED_COSINE = math.cos(math.radians(30.0))  # each roller rolls within 30 deg of the travel
TRACE_ACCEL_M_S2 = 0.5  # the arm's ramp to the travel speed: 20 ms at 10 mm/s
TARE_FRAMES = 15  # felt frames averaged for the tare (0.5 s at 30 Hz)
TARE_TIMEOUT_S = 1.5  # both rollers must have felt the cable this soon for a tare
PULL_FILTER_S = 0.2  # time constant of the felt pull's low-pass: the shear is noisy
TARE_KEY = "/cable/shear_tare_n"


class TraceCable(ObjectMotion):
    """Run the hand along a pinched cable, feeding it through; keep it centred and taut by touch."""

    type_name = "trace_cable"
    uses_controllers = (CONTACT_KINEMATICS, CENTRING_LOOP)

    @dataclass(frozen=True)
    class Params:
        direction: tuple[float, float, float] = param(
            "which way the hand travels, along the cable (base frame, normalised); both"
            " rollers must already roll along it, within 30 deg"
        )
        distance_m: float = param("how far to travel; SUCCESS there", range=(0.0, 0.5))
        anchor: str = param(
            "where the cable's anchor is, seen along the travel", choices=ANCHOR_SIDES
        )
        speed_m_s: float = param("travel speed", 0.01, range=(0.001, 0.1))
        centre: bool = param(
            "steer the pivots to keep the felt contact at the rollers' mid-length",
            True,
        )
        tension_n: float | None = param(
            "felt pull of the cable towards its anchor to hold, both rollers together, from"
            " the tare (null: feed at the travel speed, ignoring shear)",
            None,
            range=(0.0, 10.0),
        )
        retare: bool = param(
            "take a new tare even if an earlier trace left one on the blackboard (the first"
            " trace after a new grasp)",
            False,
        )
        centring_gain_1_s: float = param(
            "steering velocity per metre the contact is off the rollers' middle",
            1.0,
            range=(0.0, 50.0),
        )
        centring_integral_gain_1_s2: float = param(
            "steering velocity per metre-second off the middle (holds against a steady walk)",
            1.0,
            range=(0.0, 100.0),
        )
        max_steering_m_s: float = param(
            "fastest steering along the rollers", 0.0015, range=(0.0, 0.05)
        )
        tension_gain_m_s_n: float = param(
            "extra feed towards the anchor per newton of pull above target (proportional)",
            0.03,
            range=(0.0, 1.0),
        )
        tension_integral_gain_m_s2_n: float = param(
            "extra feed towards the anchor per newton-second of pull above target",
            0.005,
            range=(0.0, 10.0),
        )
        max_trim_m_s: float = param(
            "largest change of the feed from the travel speed", 0.005, range=(0.0, 0.1)
        )
        lost_after_s: float = param(
            "FAILURE when neither roller has felt the cable for this long (only when a loop"
            " uses touch)",
            0.3,
            range=(0.0, None),
        )
        timeout_s: float | None = param(
            "FAILURE if the distance is not covered in this run time (null: twice the"
            " time at speed, plus 2 s)",
            None,
            range=(0.0, None),
        )

        def __post_init__(self) -> None:
            if self.distance_m <= 0.0:
                raise ParamValueError("distance_m must be above 0")
            if not np.linalg.norm(self.direction) > 0.0:
                raise ParamValueError("direction must not be the zero vector")

    inputs = (
        HAND_STATE,
        ARM_STATE,
        TACTILE_PORTS["A"],
        TACTILE_PORTS["B"],
        Port("shear_tare", "per finger, the shear (along, around) taken as no load (N)", TARE_KEY),
    )
    outputs = (
        Port(
            "pull_n",
            "the felt pull of the cable towards its anchor, both rollers (one felt: twice"
            " its), from the tare, low-passed (N)",
            "/cable/pull_n",
        ),
        Port("shear_tare", "per finger, the shear (along, around) taken as no load (N)", TARE_KEY),
    )
    start_position_m: np.ndarray
    travel_base: np.ndarray  # unit, base frame
    misfed: list[str]  # fingers whose rollers, at the start, do not roll along the travel
    tare_samples: dict[str, dict[int, tuple[float, float]]]  # per finger, by frame sequence
    tare_n: dict[str, tuple[float, float]] | None
    centring: CentringLoop
    pull_error_integral: float  # of the pull's error over time (N s)
    last_contact_s: float
    pull_n: float | None  # felt, low-passed; None until first felt

    def start(self) -> None:
        super().start()
        self.start_position_m = np.array(arm_state(self).tcp_pose.position_m)
        direction = np.array(self.params.direction, float)
        self.travel_base = direction / np.linalg.norm(direction)
        arm, state = arm_state(self), hand_state(self)
        travel_o = rotation_matrix(arm.tcp_pose.rotation_rad).T @ self.travel_base
        self.misfed = [
            f for f in FINGERS if not _feeds_along(f, state.fingers[f].pivot_rad, travel_o)
        ]
        self.tare_samples = {f: {} for f in FINGERS}
        p = self.params
        self.tare_n = None if p.tension_n is None or p.retare else self.read("shear_tare")
        assert self.ctx is not None
        self.centring = self.ctx.controllers[CENTRING_LOOP](
            p.centring_gain_1_s, p.centring_integral_gain_1_s2, p.max_steering_m_s
        )
        self.pull_error_integral = 0.0
        self.last_contact_s = 0.0
        self.pull_n = None

    @property
    def uses_touch(self) -> bool:
        return self.params.centre or self.params.tension_n is not None

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        arm, state = arm_state(self), hand_state(self)
        if arm.protective_stop:
            self.feedback_message = "the arm went into a protective stop"
            return Status.FAILURE
        if self.misfed:
            self.feedback_message = (
                f"finger {' and '.join(self.misfed)} cannot feed the cable along"
                f" {np.round(self.travel_base, 3).tolist()}: pivot the rollers first so that"
                " they roll along it"
            )
            return Status.FAILURE
        tool_rotation = rotation_matrix(arm.tcp_pose.rotation_rad)
        travel_o = tool_rotation.T @ self.travel_base
        travel_o[0] = 0.0  # along the grasp axis nothing is fed: the base joints follow
        travel_o /= max(float(np.linalg.norm(travel_o)), 1e-9)
        travelled_m = float(
            (np.array(arm.tcp_pose.position_m) - self.start_position_m) @ self.travel_base
        )
        if travelled_m >= p.distance_m:
            self.feedback_message = (
                f"traced {travelled_m * 1000:.0f} mm along the cable {self._anchor_words()}"
            )
            return Status.SUCCESS
        timeout_s = p.timeout_s if p.timeout_s is not None else 2 * p.distance_m / p.speed_m_s + 2
        if self.timed_out(timeout_s):
            self.feedback_message = (
                f"traced only {travelled_m * 1000:.0f} of {p.distance_m * 1000:.0f} mm"
                f" in {timeout_s:g} s"
            )
            return Status.FAILURE
        frames = felt_frames(self) if self.uses_touch else {}
        if self.uses_touch:
            now_s = self.elapsed_s()
            if frames:
                self.last_contact_s = now_s
            elif now_s - self.last_contact_s >= p.lost_after_s:
                self.feedback_message = (
                    f"dropped the cable: no contact on either roller for {p.lost_after_s:g} s"
                )
                return Status.FAILURE
        if p.tension_n is not None and self.tare_n is None:
            self._take_tare(frames)  # hold still until the tare is in
            if self.tare_n is None:
                unfelt = [f for f in FINGERS if len(self.tare_samples[f]) < TARE_FRAMES]
                if self.elapsed_s() >= TARE_TIMEOUT_S:
                    self.feedback_message = (
                        f"cannot tare the felt shear: finger {' and '.join(unfelt)} felt the"
                        f" cable in fewer than {TARE_FRAMES} frames in {TARE_TIMEOUT_S:g} s"
                    )
                    return Status.FAILURE
                self.ctx.arm.speed_linear((0.0,) * 6, TRACE_ACCEL_M_S2)
                self.feedback_message = "taring the felt shear"
                return Status.RUNNING
        travel = p.speed_m_s * self.travel_base
        self.ctx.arm.speed_linear((*travel, 0.0, 0.0, 0.0), TRACE_ACCEL_M_S2)
        feed_m_s = p.speed_m_s + self._tension_trim_m_s(frames, state, travel_o)
        cable_o = -feed_m_s * travel_o + self._steering_o(frames, state)
        try:
            targets = self.kinematics.finger_commands(
                ObjectTwist(linear_m_s=tuple(cable_o)),
                self._contacts(state),
                self.pivot_commands_rad,
            )
        except ValueError as error:
            self.feedback_message = f"cannot feed the cable: {error}"
            return Status.FAILURE
        self.send(targets)
        pull = ""
        if self.pull_n is not None:
            self.write("pull_n", self.pull_n)
            pull = f"; pull {self.pull_n:+.2f} N"
        self.feedback_message = (
            f"traced {travelled_m * 1000:.0f} mm{pull}; contact"
            f" {np.linalg.norm(self.centring.offset_m) * 1000:.1f} mm off the rollers' middle"
        )
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        super().terminate(new_status)
        if self.ctx is not None and run_ends(self, new_status):
            self.ctx.arm.stop()

    # --- the line, the tare and the two loops ------------------------------------------
    def _take_tare(self, frames: dict[str, TactileFrame]) -> None:
        for finger, frame in frames.items():
            self.tare_samples[finger][frame.sequence] = frame.shear_n
        if all(len(s) >= TARE_FRAMES for s in self.tare_samples.values()):
            self.tare_n = {
                f: tuple(np.mean(list(s.values()), axis=0).tolist())
                for f, s in self.tare_samples.items()
            }
            self.write("shear_tare", self.tare_n)

    def _steering_o(self, frames: dict[str, TactileFrame], state: HandState) -> np.ndarray:
        """A velocity of the cable along the rollers' axes, back towards their middle: the
        controller turns it into a steer of the pivots. A tick without a frame keeps the
        last offset and does not integrate it."""
        assert self.ctx is not None
        p = self.params
        if not p.centre:
            return np.zeros(3)
        if frames:
            offsets = [
                contact_offset_m(f, frame, state.fingers[f].pivot_rad, "along")
                for f, frame in frames.items()
            ]
            self.centring.feel(np.mean(offsets, axis=0), 1.0 / self.ctx.rate_hz)
        return np.array([0.0, *self.centring.correction_m_s()])

    def _tension_trim_m_s(
        self, frames: dict[str, TactileFrame], state: HandState, travel_o: np.ndarray
    ) -> float:
        """The feed's change from the travel speed that brings the felt pull to target.

        A tick without a frame keeps the last pull; the error is integrated only while the
        trim is not held at its limit the same way (no wind-up).
        """
        assert self.ctx is not None
        p = self.params
        if p.tension_n is None or self.tare_n is None:
            return 0.0
        towards_anchor = travel_o if p.anchor == "ahead" else -travel_o
        if frames:
            pulls = [
                float(self._drag_o(f, frame, state) @ towards_anchor) for f, frame in frames.items()
            ]
            pull_n = float(np.mean(pulls)) * len(FINGERS)
            if self.pull_n is None:
                self.pull_n = pull_n
            self.pull_n += min(1.0, 1.0 / (self.ctx.rate_hz * PULL_FILTER_S)) * (
                pull_n - self.pull_n
            )
        if self.pull_n is None:
            return 0.0
        error_n = self.pull_n - p.tension_n
        towards_anchor_m_s = (
            p.tension_gain_m_s_n * error_n
            + p.tension_integral_gain_m_s2_n * self.pull_error_integral
        )
        held = abs(towards_anchor_m_s) >= p.max_trim_m_s and towards_anchor_m_s * error_n > 0
        if frames and not held:
            self.pull_error_integral += error_n / self.ctx.rate_hz
        towards_anchor_m_s = max(-p.max_trim_m_s, min(p.max_trim_m_s, towards_anchor_m_s))
        # the rollers feed the cable against the travel: more of it towards an anchor
        # ahead is a slower feed, towards one behind a faster one
        return -towards_anchor_m_s if p.anchor == "ahead" else towards_anchor_m_s

    def _drag_o(self, finger: str, frame: TactileFrame, state: HandState) -> np.ndarray:
        """The drag the cable exerts on finger's gel beyond the tare, in frame O (N)."""
        assert self.tare_n is not None
        along_n, around_n = np.subtract(frame.shear_n, self.tare_n[finger])
        return patch_vector_o(finger, state.fingers[finger].pivot_rad, along_n, around_n)

    def _contacts(self, state: HandState) -> dict[str, FingerContact]:
        """Both contacts on the grasp axis at the base joints' half-width, at the rollers'
        mid-length (the centring keeps them near it)."""
        return {f: FingerContact(base_joint_half_width_m(state)) for f in FINGERS}

    def _anchor_words(self) -> str:
        return "towards its anchor" if self.params.anchor == "ahead" else "away from its anchor"


def _feeds_along(finger: str, pivot_rad: float, travel_o: np.ndarray) -> bool:
    """Whether finger's roller, at its pivot, rolls along `travel_o` (either way)."""
    return abs(float(surface_direction(finger, pivot_rad) @ travel_o)) >= MIN_FEED_COSINE
