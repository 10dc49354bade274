"""Tactile checks and events: contact on a roller, and the shear transient of card picking.

They read only the TactileFrames sensors publish at `/tactile/<finger>`. A sudden change
in shear tells one card from several in the grasp (paper, card picking demo).
"""

from __future__ import annotations

from dataclasses import dataclass

from py_trees.common import Status

from trrg_bt.node import Condition, Port
from trrg_bt.params import param
from trrg_bt.tactile import TactileFrame

from .base import SINGLE_FINGER_CHOICES, TACTILE, TimedAction


class ContactDetected(Condition):
    """SUCCESS if finger's latest TactileFrame reports contact (with at least min_force_n)."""

    type_name = "contact_detected"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("whose roller sensor to check", "A", choices=SINGLE_FINGER_CHOICES)
        min_force_n: float | None = param(
            "also require this normal force (null: any contact)", None, range=(0.0, None)
        )

    inputs = (TACTILE,)

    def update(self) -> Status:
        p = self.params
        frame: TactileFrame | None = self.read(TACTILE.name)
        if frame is None:
            self.feedback_message = (
                f"no tactile frame from finger {p.finger} yet (at '{self.port_key(TACTILE.name)}')"
            )
            return Status.FAILURE
        if frame.quality.stale:
            self.feedback_message = (
                f"tactile frame of finger {p.finger} is stale"
                f" (captured at {frame.capture_time_s:.3f} s)"
            )
            return Status.FAILURE
        if not frame.contact:
            self.feedback_message = f"no contact on finger {p.finger}"
            return Status.FAILURE
        if p.min_force_n is not None and frame.normal_force_n < p.min_force_n:
            self.feedback_message = (
                f"contact on finger {p.finger} at {frame.normal_force_n:.2f} N,"
                f" below min_force_n {p.min_force_n:g} N"
            )
            return Status.FAILURE
        self.feedback_message = f"contact on finger {p.finger} at {frame.normal_force_n:.2f} N"
        return Status.SUCCESS


class WatchShearTransient(TimedAction):
    """RUNNING until a new TactileFrame in contact shows a shear transient >= threshold_n_s."""

    type_name = "watch_shear_transient"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("whose roller sensor to watch", "A", choices=SINGLE_FINGER_CHOICES)
        threshold_n_s: float = param(
            "shear_transient_n_s that counts as the event", 20.0, range=(0.0, None)
        )
        settle_s: float = param(
            "ignore frames captured this long after the start: the shear's own rise as a"
            " motion started with this node gets going",
            0.0,
            range=(0.0, None),
        )
        timeout_s: float | None = param(
            "FAILURE after this run time without the event (null: wait for ever)",
            None,
            range=(0.0, None),
        )

    inputs = (TACTILE,)
    outputs = (Port("transient_time_s", "capture time of the frame that showed the transient"),)
    peak_n_s: float  # largest transient seen so far in contact, for the timeout message

    def start(self) -> None:
        self.peak_n_s = 0.0

    def update(self) -> Status:
        p = self.params
        frame: TactileFrame | None = self.read(TACTILE.name)
        # Frames captured before the node started (and settled) belong to an earlier motion.
        settled_s = self.started_s + p.settle_s
        if frame is not None and frame.contact and frame.capture_time_s > settled_s:
            self.peak_n_s = max(self.peak_n_s, frame.shear_transient_n_s)
            if frame.shear_transient_n_s >= p.threshold_n_s:
                self.write("transient_time_s", frame.capture_time_s)
                self.feedback_message = (
                    f"shear transient {frame.shear_transient_n_s:.1f} N/s on finger {p.finger}"
                    f" at {frame.capture_time_s:.3f} s"
                )
                return Status.SUCCESS
        if self.timed_out(p.timeout_s):
            self.feedback_message = (
                f"no shear transient >= {p.threshold_n_s:g} N/s on finger {p.finger}"
                f" within {p.timeout_s:g} s (peak {self.peak_n_s:.1f} N/s)"
            )
            return Status.FAILURE
        self.feedback_message = (
            f"watching finger {p.finger}: peak {self.peak_n_s:.1f} of {p.threshold_n_s:g} N/s"
        )
        return Status.RUNNING
