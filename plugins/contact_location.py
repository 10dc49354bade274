"""Where the contact is on a roller, in the hand's words: its horizontal offset v_s.

The paper's rolling-vs-regrasping experiment records the horizontal contact location on
the sensing patch in every condition, open loop too (Fig. 6A). `feel_contact_location`
publishes it on the blackboard every tick a contact is felt and acts on nothing, so an
open-loop tree that runs it beside its task reads touch without using it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from py_trees.common import Status

from trrg_bt.hal.tactile_frame import TactileFrame
from trrg_bt.hand_model.contact_kinematics import roller_axis, surface_direction
from trrg_bt.plugins.base import (
    HAND_STATE,
    SINGLE_FINGER_CHOICES,
    TACTILE,
    TimedAction,
    fresh_contact,
    hand_state,
)
from trrg_bt.tree.node import Port
from trrg_bt.tree.params import param

V_S_KEY = "/contact/v_s_mm"


def horizontal_offset_mm(finger: str, pivot_rad: float, centroid_mm: tuple[float, float]) -> float:
    """v_s: the contact's offset from the patch centre along frame O's y (the direction
    across the fingers, horizontal when the tool points down), whatever the pivot (mm)."""
    along_mm, around_mm = centroid_mm
    on_patch = along_mm * roller_axis(finger, pivot_rad) - around_mm * surface_direction(
        finger, pivot_rad
    )
    return float(on_patch[1])


class FeelContactLocation(TimedAction):
    """Publish finger's horizontal contact offset v_s (NaN without contact); RUNNING."""

    type_name = "feel_contact_location"

    @dataclass(frozen=True)
    class Params:
        finger: str = param("whose sensing patch to read", "A", choices=SINGLE_FINGER_CHOICES)
        duration_s: float | None = param(
            "SUCCESS after this run time (null: run until stopped)", None, range=(0.0, None)
        )

    inputs = (HAND_STATE, TACTILE)
    outputs = (Port("v_s_mm", "horizontal contact offset on the patch (mm; NaN: none)", V_S_KEY),)

    def update(self) -> Status:
        p = self.params
        frame: TactileFrame | None = self.read(TACTILE.name)
        v_s_mm = math.nan
        if fresh_contact(frame):
            assert frame is not None
            pivot_rad = hand_state(self).fingers[p.finger].pivot_rad
            v_s_mm = horizontal_offset_mm(p.finger, pivot_rad, frame.contact_centroid_mm)
        self.write("v_s_mm", v_s_mm)
        if p.duration_s is not None and self.timed_out(p.duration_s):
            self.feedback_message = f"felt finger {p.finger}'s contact for {p.duration_s:g} s"
            return Status.SUCCESS
        felt = "no contact" if math.isnan(v_s_mm) else f"v_s {v_s_mm:+.2f} mm"
        self.feedback_message = f"finger {p.finger}: {felt}"
        return Status.RUNNING
