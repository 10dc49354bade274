"""Grasp and release: the base joints under current-limited position control (paper, Methods).

A finger's grip position is its roller surface's distance from the hand's mid-plane, so the
width between the rollers is the sum of both fingers' positions. Grip commands stay
latched when a node ends, so a grasp keeps holding after `grasp` has succeeded.
"""

from __future__ import annotations

from dataclasses import dataclass

from py_trees.common import Status

from trrg_bt.hal.hand import FingerState
from trrg_bt.hand_model.limits import (
    FINGERS,
    GRIP_PAST_MIDPLANE_M,
    MAX_GRIP_FORCE_N,
    MAX_GRIP_POSITION_M,
)
from trrg_bt.plugins.base import (
    FINGER_CHOICES,
    HAND_STATE,
    TimedAction,
    finger_label,
    finger_names,
    hand_state,
)
from trrg_bt.tree.params import ParamValueError, param

MAX_WIDTH_M = 2 * MAX_GRIP_POSITION_M
TOUCH_FORCE_N = 0.5  # a finger measuring less presses on nothing
FULLY_CLOSED_M = 0.0005  # a finger this close to the mid-plane has closed on nothing
CLOSED_EMPTY_S = 0.1  # ... if it still presses nothing this much later


def _mm(position_m: float) -> str:
    return f"{position_m * 1000:.1f} mm"


class Grasp(TimedAction):
    """Close both fingers until each presses with force_n (or to width_m); rollers stay locked."""

    type_name = "grasp"

    @dataclass(frozen=True)
    class Params:
        force_n: float = param(
            "normal force each finger presses with; with width_m, the most it may press",
            10.0,
            range=(0.0, MAX_GRIP_FORCE_N),
        )
        width_m: float | None = param(
            "close to this width between the rollers instead of until force_n is reached",
            None,
            range=(0.0, MAX_WIDTH_M),
        )
        force_tolerance_n: float = param(
            "how close to force_n a finger's measured force must come", 1.0, range=(0.0, None)
        )
        width_tolerance_m: float = param(
            "how close to width_m the width between the rollers must come",
            0.001,
            range=(0.0, None),
        )
        timeout_s: float = param(
            "run time allowed to establish the grasp before FAILURE", 3.0, range=(0.0, None)
        )

        def __post_init__(self) -> None:
            if self.width_m is None and self.force_n <= self.force_tolerance_n:
                raise ParamValueError(
                    f"force_n ({self.force_n:g} N) must exceed force_tolerance_n"
                    f" ({self.force_tolerance_n:g} N), or the grasp succeeds without touching"
                )

    inputs = (HAND_STATE,)

    def start(self) -> None:
        assert self.ctx is not None
        p = self.params
        # Force mode aims past the mid-plane, so that the base joint's current limit, not its
        # position, stops it at the object, however thin and however far off its zero.
        target_m = -GRIP_PAST_MIDPLANE_M if p.width_m is None else p.width_m / 2
        state = hand_state(self)
        self._closed_since_s: float | None = None
        for name, finger in self.ctx.hand.fingers.items():
            finger.command_grip(target_m, p.force_n)
            finger.command_roller_angle(state.fingers[name].roller_angle_rad)  # locked

    def update(self) -> Status:
        p = self.params
        fingers = hand_state(self).fingers
        if p.width_m is None:
            problems = self._force_problems(fingers)
        else:
            problems = [self._width_problem(n, fingers[n]) for n in sorted(fingers)]
            problems = [problem for problem in problems if problem]
        if not problems:
            return self.reached(self._established(fingers))
        if p.width_m is None and self._closed_on_nothing(fingers):
            self.feedback_message = "both fingers closed fully without touching anything"
            return Status.FAILURE
        problem = "; ".join(problems)
        return self.not_yet(
            p.timeout_s, f"closing: {problem}", f"{problem} after {p.timeout_s:g} s"
        )

    def _closed_on_nothing(self, fingers: dict[str, FingerState]) -> bool:
        """Both fingers at the mid-plane pressing nothing, and still so CLOSED_EMPTY_S later
        (a sheet thinner than FULLY_CLOSED_M is touched there before its force rises)."""
        if not all(
            f.grip_position_m <= FULLY_CLOSED_M and f.grip_force_n < TOUCH_FORCE_N
            for f in fingers.values()
        ):
            self._closed_since_s = None
            return False
        if self._closed_since_s is None:
            self._closed_since_s = self.elapsed_s()
        return self.elapsed_s() - self._closed_since_s >= CLOSED_EMPTY_S

    def _force_problems(self, fingers: dict[str, FingerState]) -> list[str]:
        """Why the fingers are not yet pressing with force_n; empty once they all are."""
        p = self.params
        pressing_wrong = {
            name: finger.grip_force_n
            for name, finger in sorted(fingers.items())
            if abs(finger.grip_force_n - p.force_n) > p.force_tolerance_n
        }
        untouched = tuple(n for n, force_n in pressing_wrong.items() if force_n < TOUCH_FORCE_N)
        problems = [f"no contact on {finger_label(untouched)}"] if untouched else []
        problems += [
            f"finger {name} presses {force_n:.1f} N, not {p.force_n:g} N"
            f" (+-{p.force_tolerance_n:g} N)"
            for name, force_n in pressing_wrong.items()
            if name not in untouched
        ]
        return problems

    def _width_problem(self, name: str, finger: FingerState) -> str:
        """Why `finger` is not yet at its half of width_m, or '' if it is."""
        p = self.params
        target_m = p.width_m / 2
        if abs(finger.grip_position_m - target_m) <= p.width_tolerance_m / 2:
            return ""
        blocked = (
            " pressing at the force_n limit"
            if finger.grip_force_n >= p.force_n - p.force_tolerance_n
            else ""
        )
        return f"finger {name} at {_mm(finger.grip_position_m)}{blocked}, not {_mm(target_m)}"

    def _established(self, fingers: dict[str, FingerState]) -> str:
        width_m = sum(f.grip_position_m for f in fingers.values())
        forces = ", ".join(f"{n} {f.grip_force_n:.1f} N" for n, f in sorted(fingers.items()))
        return f"grasped at {_mm(width_m)} width, {forces}"


PINCH_VELOCITY_FILTER_S = 0.02  # the pinch centre's velocity, low-passed over this


class CentrePinch(TimedAction):
    """Keep a force grasp's pinch on the mid-plane: the far finger presses harder; RUNNING."""

    # Two fingers that each press with the same force hold the object at no place in
    # particular along the grasp axis: anything that pushes it along (a corner of a turning
    # prism passing a roller) moves it and both fingers for good, until it leaves the hand.
    # Splitting the squeeze unevenly, more from the finger the pinch has moved towards,
    # gives the pinch a spring to the mid-plane while the squeeze stays what the grasp set.
    # The spring needs a damper: the object and both fingers ride on it, and the grip's
    # force loop lags, so on its own it rings and the ringing grows (a spinning ellipse was
    # thrown 28 mm each way within 2 s at 300 N/m).
    type_name = "centre_pinch"

    @dataclass(frozen=True)
    class Params:
        force_n: float | None = param(
            "the squeeze: the mean of the fingers' forces (default: what the grasp set)",
            None,
            range=(0.0, MAX_GRIP_FORCE_N),
        )
        stiffness_n_m: float = param(
            "extra force from the far finger, and less from the near one, per metre the"
            " pinch's centre is off the mid-plane",
            300.0,
            range=(0.0, 10000.0),
        )
        max_split_n: float = param(
            "most force either finger's share may differ from the squeeze by (and never"
            " more than half the squeeze)",
            2.0,
            range=(0.0, MAX_GRIP_FORCE_N),
        )
        damping_n_s_m: float = param(
            "extra force from the finger the pinch is moving away from, per metre per second"
            " it moves along the grasp axis",
            30.0,
            range=(0.0, 1000.0),
        )

    inputs = (HAND_STATE,)
    squeeze_n: float
    last_centre_m: float | None
    centre_velocity_m_s: float

    def start(self) -> None:
        assert self.ctx is not None
        p = self.params
        limits = [finger.command.grip_force_limit_n for finger in self.ctx.hand.fingers.values()]
        self.squeeze_n = p.force_n if p.force_n is not None else sum(limits) / len(limits)
        self.last_centre_m = None
        self.centre_velocity_m_s = 0.0

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        fingers = hand_state(self).fingers
        first, second = FINGERS  # A on the grasp axis's + side, B on its - side
        centre_m = (fingers[first].grip_position_m - fingers[second].grip_position_m) / 2
        period_s = 1.0 / self.ctx.rate_hz
        if self.last_centre_m is not None:
            velocity = (centre_m - self.last_centre_m) / period_s
            share = period_s / (PINCH_VELOCITY_FILTER_S + period_s)
            self.centre_velocity_m_s += share * (velocity - self.centre_velocity_m_s)
        self.last_centre_m = centre_m
        most_n = min(p.max_split_n, self.squeeze_n / 2)  # the near finger keeps pressing
        push_n = p.stiffness_n_m * centre_m + p.damping_n_s_m * self.centre_velocity_m_s
        split_n = min(max(push_n, -most_n), most_n)
        self._press({first: self.squeeze_n + split_n, second: self.squeeze_n - split_n})
        self.feedback_message = (
            f"pinch centre {centre_m * 1000:+.1f} mm towards {first if centre_m >= 0 else second},"
            f" pressing {first} {self.squeeze_n + split_n:.1f} N, {second}"
            f" {self.squeeze_n - split_n:.1f} N"
        )
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        # Leave an even squeeze latched for whatever comes next, or the safe stop's held grip.
        if self.ctx is not None and new_status != Status.RUNNING and hasattr(self, "squeeze_n"):
            self._press({name: self.squeeze_n for name in FINGERS})

    def _press(self, forces_n: dict[str, float]) -> None:
        assert self.ctx is not None
        for name, force_n in forces_n.items():
            finger = self.ctx.hand.finger(name)
            finger.command_grip(finger.command.grip_position_m, force_n)


class Release(TimedAction):
    """Open finger A, B or both to a position (default fully open) or a width between rollers."""

    type_name = "release"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("the finger to open", "both", choices=FINGER_CHOICES)
        position_m: float | None = param(
            "roller surface to mid-plane for each opened finger (default: fully open)",
            None,
            range=(0.0, MAX_GRIP_POSITION_M),
        )
        width_m: float | None = param(
            "width between the rollers instead; one finger opens by what the other leaves",
            None,
            range=(0.0, MAX_WIDTH_M),
        )
        force_limit_n: float = param(
            "base joint force limit while opening", 20.0, range=(0.0, MAX_GRIP_FORCE_N)
        )
        tolerance_m: float = param(
            "how close to its target position a finger counts as open", 0.002, range=(0.0, None)
        )
        timeout_s: float = param("run time allowed to open before FAILURE", 3.0, range=(0.0, None))

        def __post_init__(self) -> None:
            if self.position_m is not None and self.width_m is not None:
                raise ParamValueError("give position_m or width_m, not both")

    inputs = (HAND_STATE,)
    targets_m: dict[str, float]  # per finger, fixed when the node starts

    def start(self) -> None:
        assert self.ctx is not None
        fingers = hand_state(self).fingers
        self.targets_m = {}
        for name in finger_names(self.params.finger):
            # Release never closes: a finger already further open stays where it is.
            target_m = max(self._target_m(name, fingers), fingers[name].grip_position_m)
            self.targets_m[name] = target_m
            self.ctx.hand.finger(name).command_grip(target_m, self.params.force_limit_n)

    def _target_m(self, name: str, fingers: dict[str, FingerState]) -> float:
        p = self.params
        if p.position_m is not None:
            return p.position_m
        if p.width_m is None:
            return MAX_GRIP_POSITION_M
        if p.finger == "both":
            return p.width_m / 2
        other = next(n for n in fingers if n != name)
        return min(max(p.width_m - fingers[other].grip_position_m, 0.0), MAX_GRIP_POSITION_M)

    def update(self) -> Status:
        p = self.params
        fingers = hand_state(self).fingers
        short = {
            name: target_m - fingers[name].grip_position_m
            for name, target_m in self.targets_m.items()
            if fingers[name].grip_position_m < target_m - p.tolerance_m
        }
        if not short:
            opened = ", ".join(
                f"{n} at {_mm(fingers[n].grip_position_m)}" for n in sorted(self.targets_m)
            )
            return self.reached(f"open: {opened}")
        lagging = "; ".join(
            f"finger {n} at {_mm(fingers[n].grip_position_m)},"
            f" {_mm(gap_m)} short of {_mm(self.targets_m[n])}"
            for n, gap_m in sorted(short.items())
        )
        return self.not_yet(
            p.timeout_s, f"opening: {lagging}", f"{lagging} after {p.timeout_s:g} s"
        )
