"""The `prism_turn` scorer: how far the prism on the table turned about its vertical axis
before it was lost, and where the tree felt the contact meanwhile (paper, Fig. 6A).

It keeps three time series for the rolling-vs-regrasping experiment, all sampled every
`PRISM_SAMPLE_EVERY_TICKS` ticks: the horizontal contact location v_s on finger A's
sensing patch as the tree's `feel_contact_location` node publishes it on
`/contact/v_s_mm` from the `TactileFrame` the tree reads (NaN while it feels no
contact), and, from the simulator's ground truth, the prism's turn about world z and how
far its centre is (horizontally) from the rollers' midpoint, below the TCP.
The prism is **lost** at the first sample at which it has tipped over
(`PRISM_TIPPED_RAD`), its centre has left the line between the roller centres by
`PRISM_LOST_OFFSET_M`, or no roller has touched it for `PRISM_UNTOUCHED_S` (longer than
a regrasp's open phase) after the first grip. The turn counts up to the loss.

The verdict is a success when the prism was never lost and turned at least
`min_revolutions` (the tree's blackboard `/prism_min_revolutions`, default 0).
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.errors import UsageError
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_matrix, rotation_vector
from trrg_bt.runtime.scoring import SampledScorer, Verdict, ground_truth_of

PRISM_SAMPLE_EVERY_TICKS = 2  # 50 Hz at 100 Hz ticks
PRISM_TIPPED_RAD = math.radians(25.0)  # its vertical axis this far off world z
PRISM_LOST_OFFSET_M = 0.02  # its centre this far (horizontally) from the rollers' midpoint
PRISM_UNTOUCHED_S = 2.0
PRISM_TOUCH_N = 0.2  # a roller pressing this hard touches it
V_S_KEY = "/contact/v_s_mm"  # what `feel_contact_location` publishes
V_S_NODE = "feel_contact_location"


class PrismTurnScorer(SampledScorer):
    """Records v_s and the prism's turn; judges whether it stayed in the hand."""

    def __init__(self, min_revolutions: float = 0.0, every_ticks: int = PRISM_SAMPLE_EVERY_TICKS):
        super().__init__(every_ticks)
        self.min_revolutions = min_revolutions
        self.times_s: list[float] = []
        self.v_s_mm: list[float] = []
        self.turn_rad: list[float] = []  # about world z since the start, unwrapped
        self.off_centre_mm: list[float] = []  # NaN while the tool does not point down
        self.lost_s: float | None = None
        self.lost_reason = ""
        self._turned_rad = 0.0
        self._turn_at_loss_rad: float | None = None
        self._previous_rotation: np.ndarray | None = None
        self._last_touch_s: float | None = None  # None: never gripped yet

    def sample(self, run) -> None:
        truth = run.backend.ground_truth()
        now_s = truth.time_s
        body = truth.objects["prism"]
        rotation = body.rotation
        if self._previous_rotation is not None:
            step = rotation_vector(rotation @ self._previous_rotation.T)
            self._turned_rad += float(step[2])
        self._previous_rotation = rotation
        self.times_s.append(now_s)
        self.turn_rad.append(self._turned_rad)
        self.v_s_mm.append(float(run.context.blackboard.get(V_S_KEY, math.nan)))
        centre_m = np.asarray(body.position_m)
        off_centre_m = _off_centre_m(truth.tcp_pose, centre_m)
        self.off_centre_mm.append(math.nan if off_centre_m is None else off_centre_m * 1000)
        if self.lost_s is None:
            reason = self._lost(truth, rotation, off_centre_m, now_s)
            if reason is not None:
                self.lost_s, self.lost_reason = now_s, reason
                self._turn_at_loss_rad = self._turned_rad

    def _lost(
        self, truth, rotation: np.ndarray, off_centre_m: float | None, now_s: float
    ) -> str | None:
        if math.acos(min(1.0, max(-1.0, float(rotation[2, 2])))) > PRISM_TIPPED_RAD:
            return "tipped over"
        if off_centre_m is not None and off_centre_m > PRISM_LOST_OFFSET_M:
            return f"slid {off_centre_m * 1000:.0f} mm out from between the rollers"
        touched = any(
            sum(c.normal_force_n for c in truth.contacts_between("prism", f"{f}_roller*"))
            >= PRISM_TOUCH_N
            for f in FINGERS
        )
        if touched:
            self._last_touch_s = now_s
        elif self._last_touch_s is not None and now_s - self._last_touch_s >= PRISM_UNTOUCHED_S:
            return f"untouched by either roller for {PRISM_UNTOUCHED_S:g} s"
        return None

    @property
    def revolutions(self) -> float:
        """Turns about the vertical axis before the loss (all of them if never lost)."""
        turned = self._turn_at_loss_rad if self._turn_at_loss_rad is not None else self._turned_rad
        return abs(turned) / (2 * math.pi)

    def series(self) -> dict:
        """The recorded run as plain data (it crosses process lines)."""
        return {
            "time_s": list(self.times_s),
            "v_s_mm": list(self.v_s_mm),
            "turn_rad": list(self.turn_rad),
            "off_centre_mm": list(self.off_centre_mm),
            "revolutions": self.revolutions,
            "lost_s": self.lost_s,
            "lost_reason": self.lost_reason,
        }

    def verdict(self) -> Verdict:
        turns = f"{self.revolutions:.2f} revolutions"
        if self.lost_s is not None:
            detail = f"lost after {turns} at t={self.lost_s:.2f} s: {self.lost_reason}"
            return Verdict(False, None, detail, data=self.series())
        if self.revolutions < self.min_revolutions:
            detail = f"held, but only {turns} of {self.min_revolutions:g}"
            return Verdict(False, None, detail, data=self.series())
        done_s = self.times_s[-1] if self.times_s else None
        return Verdict(True, done_s, f"{turns}, held", data=self.series())


def _off_centre_m(tcp, centre_m: np.ndarray) -> float | None:
    """The prism centre's horizontal distance from the TCP, under which the rollers' midpoint
    lies while the tool points down (None otherwise)."""
    if rotation_matrix(tcp.rotation_rad)[2, 2] >= 0:
        return None
    return float(np.hypot(*(centre_m[:2] - np.asarray(tcp.position_m[:2]))))


def prism_turn_scorer(tree, backend) -> PrismTurnScorer:
    """The `prism_turn` scorer, for the simulator's 'prism' scene."""
    ground_truth_of(backend, "prism_turn")
    from trrg_bt.drivers.sim.backend import SimBackend

    if not isinstance(backend, SimBackend) or "prism" not in backend.scene.object_bodies:
        raise UsageError("scorer 'prism_turn' needs the simulator's 'prism' scene (--backend sim)")
    if not any(node.type_name == V_S_NODE for node in tree.nodes):
        raise UsageError(
            f"scorer 'prism_turn' records the contact location the tree feels: run a"
            f" '{V_S_NODE}' node beside the task (trees/roll_vs_regrasp/ do)"
        )
    raw = tree.initial_blackboard.get("/prism_min_revolutions", 0.0)
    try:
        min_revolutions = float(raw)
    except (TypeError, ValueError):
        raise UsageError(
            f"scorer 'prism_turn': blackboard 'prism_min_revolutions' must be a number, got {raw!r}"
        ) from None
    return PrismTurnScorer(min_revolutions)
