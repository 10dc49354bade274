"""Roller and pivot motions: the roller under velocity control, the pivot under position control.

Rolling moves a grasped object without regrasping (paper, Fig. 3); the pivot angle about
the grasp normal sets which way a roller drives it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from py_trees.common import Status

from trrg_bt.hand_model.limits import FINGERS, MAX_ROLLER_SPEED_RAD_S, PIVOT_LIMIT_RAD
from trrg_bt.plugins.base import (
    FINGER_CHOICES,
    HAND_STATE,
    TimedAction,
    finger_label,
    finger_names,
    hand_state,
    run_ends,
)
from trrg_bt.tree.node import Action
from trrg_bt.tree.params import ParamValueError, param


class Roll(TimedAction):
    """Spin one or both rollers at speed_rad_s, for duration_s or angle_rad, else until stopped."""

    type_name = "roll"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("whose roller spins", "A", choices=FINGER_CHOICES)
        speed_rad_s: float = param(
            "roller speed; the sign sets the direction",
            1.0,
            range=(-MAX_ROLLER_SPEED_RAD_S, MAX_ROLLER_SPEED_RAD_S),
        )
        opposite: bool = param("with finger 'both', spin B the other way (-speed_rad_s)", False)
        duration_s: float | None = param(
            "SUCCESS after this run time (null: no time limit)", None, range=(0.0, None)
        )
        angle_rad: float | None = param(
            "SUCCESS once every spinning roller has turned this far (null: no angle limit)",
            None,
            range=(0.0, None),
        )

        def __post_init__(self) -> None:
            if self.opposite and self.finger != "both":
                raise ParamValueError(f"opposite needs finger 'both' (finger is '{self.finger}')")
            if self.angle_rad and self.speed_rad_s == 0.0:
                raise ParamValueError("angle_rad cannot be reached at speed_rad_s 0")

    inputs = (HAND_STATE,)
    start_angles_rad: dict[str, float]  # measured roller angles when the node started

    def velocities_rad_s(self) -> dict[str, float]:
        """The commanded roller velocity of each spinning finger."""
        p = self.params
        return {
            name: -p.speed_rad_s if p.opposite and name == "B" else p.speed_rad_s
            for name in finger_names(p.finger)
        }

    def start(self) -> None:
        assert self.ctx is not None
        fingers = hand_state(self).fingers
        self.start_angles_rad = {
            n: fingers[n].roller_angle_rad for n in finger_names(self.params.finger)
        }
        for name, velocity_rad_s in self.velocities_rad_s().items():
            self.ctx.hand.finger(name).command_roller_velocity(velocity_rad_s)

    def update(self) -> Status:
        p = self.params
        fingers = hand_state(self).fingers
        turned_rad = {
            n: abs(fingers[n].roller_angle_rad - start)
            for n, start in self.start_angles_rad.items()
        }
        turned = ", ".join(f"{n} {angle:.2f} rad" for n, angle in sorted(turned_rad.items()))
        if p.angle_rad is not None and min(turned_rad.values()) >= p.angle_rad:
            self.feedback_message = f"turned {turned}"
            return Status.SUCCESS
        if p.duration_s is not None and self.timed_out(p.duration_s):
            self.feedback_message = f"rolled {p.duration_s:g} s, turned {turned}"
            return Status.SUCCESS
        who = finger_label(tuple(self.start_angles_rad))
        self.feedback_message = f"rolling {who} at {p.speed_rad_s:g} rad/s, turned {turned}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.ctx is None or not run_ends(self, new_status):
            return
        for name in self.start_angles_rad:
            self.ctx.hand.finger(name).command_roller_velocity(0.0)


class StopRollers(Action):
    """Zero both rollers' velocity (they then hold their angle); SUCCESS at once."""

    type_name = "stop_rollers"

    def start(self) -> None:
        assert self.ctx is not None
        for name in FINGERS:
            self.ctx.hand.finger(name).command_roller_velocity(0.0)

    def update(self) -> Status:
        self.feedback_message = "rollers stopped"
        return Status.SUCCESS


class Pivot(TimedAction):
    """Turn finger A's, B's or both roller heads about the grasp normal to angle_rad."""

    type_name = "pivot"

    @dataclass(frozen=True)
    class Params:
        angle_rad: float = param(
            "pivot angle to reach (0: the roller's axis along frame O's y, square to the"
            " grasp axis)",
            range=(-PIVOT_LIMIT_RAD, PIVOT_LIMIT_RAD),
        )
        finger: str = param("whose roller head turns", "both", choices=FINGER_CHOICES)
        tolerance_rad: float = param(
            "how close to angle_rad counts as there", 0.02, range=(0.0, None)
        )
        timeout_s: float = param(
            "run time allowed to reach angle_rad before FAILURE", 2.0, range=(0.0, None)
        )

    inputs = (HAND_STATE,)

    def start(self) -> None:
        assert self.ctx is not None
        for name in finger_names(self.params.finger):
            self.ctx.hand.finger(name).command_pivot(self.params.angle_rad)

    def update(self) -> Status:
        p = self.params
        fingers = hand_state(self).fingers
        off = {
            n: fingers[n].pivot_rad
            for n in finger_names(p.finger)
            if abs(fingers[n].pivot_rad - p.angle_rad) > p.tolerance_rad
        }
        if not off:
            return self.reached(f"{finger_label(finger_names(p.finger))} at {p.angle_rad:.3f} rad")
        where = "; ".join(
            f"finger {n} pivot at {angle:.3f} rad, {abs(angle - p.angle_rad):.3f} rad"
            f" from {p.angle_rad:.3f} rad ({math.degrees(p.angle_rad):.1f} deg)"
            for n, angle in sorted(off.items())
        )
        return self.not_yet(p.timeout_s, f"pivoting: {where}", f"{where} after {p.timeout_s:g} s")
