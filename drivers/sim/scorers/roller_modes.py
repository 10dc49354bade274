"""The `roller_mode` scorer: did the rollers behave as the tree's actuation mode means
(paper, Fig. 4F)? The mode is the tree's blackboard `/roller_mode`.

From the simulator's ground truth, from the first sample at which both rollers press on
something with `MODE_PRESSED_N` (the grip has closed) to the run's end, both still
pressing then:

- **grasping**: the rollers are not back-drivable and hold by friction: neither turned by
  more than `MODE_LOCKED_RAD`, whatever pulled on them.
- **reactive**: software back-driving: both turned by more than `MODE_TURNED_RAD`, in
  opposite senses (the fingers face each other: their surfaces then move the same way at
  the contacts, with what pulls on them).
- **active**: the rollers drive the object: both turned by more than `MODE_TURNED_RAD` and
  the pen spun about its own axis by at least `MODE_ACTIVE_SHARE` of what rolling without
  slip would give it (roller turn x roller radius / pen radius).

The verdict's data gives each roller's turn and the net force on both rollers at the end.
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.errors import UsageError
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_vector
from trrg_bt.runtime.scoring import SampledScorer, Verdict, ground_truth_of

MODES = ("grasping", "reactive", "active")
MODE_SAMPLE_EVERY_TICKS = 2
MODE_PRESSED_N = 0.5
MODE_LOCKED_RAD = 0.05
MODE_TURNED_RAD = 0.1
MODE_ACTIVE_SHARE = 0.5
PEN_AXIS_LOCAL = np.array([0.0, 0.0, 1.0])


class RollerModeScorer(SampledScorer):
    """Judges one actuation mode from the rollers' true angles (and, active, the pen)."""

    def __init__(
        self,
        mode: str,
        roller_radius_m: float,
        pen_radius_m: float | None = None,
        every_ticks: int = MODE_SAMPLE_EVERY_TICKS,
    ):
        super().__init__(every_ticks)
        if mode not in MODES:
            raise ValueError(f"roller mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.mode = mode
        self.roller_radius_m, self.pen_radius_m = roller_radius_m, pen_radius_m
        self.start_angles_rad: dict[str, float] | None = None
        self.angles_rad: dict[str, float] = {}
        self.pressed_at_end = False
        self.net_roller_force_n = (0.0, 0.0, 0.0)
        self.pen_spin_rad = 0.0
        self._pen_rotation: np.ndarray | None = None

    def sample(self, run) -> None:
        truth = run.backend.ground_truth()
        fingers = truth.fingers
        self.pressed_at_end = all(
            fingers[f].contact_normal_force_n >= MODE_PRESSED_N for f in FINGERS
        )
        self.angles_rad = {f: fingers[f].roller_angle_rad for f in FINGERS}
        self.net_roller_force_n = tuple(
            float(a + b)
            for a, b in zip(fingers["A"].contact_force_n, fingers["B"].contact_force_n, strict=True)
        )
        if self.start_angles_rad is None and self.pressed_at_end:
            self.start_angles_rad = dict(self.angles_rad)
        if self.pen_radius_m is not None and "pen" in truth.objects:
            rotation = truth.objects["pen"].rotation
            if self._pen_rotation is not None and self.start_angles_rad is not None:
                step = rotation_vector(self._pen_rotation.T @ rotation)
                self.pen_spin_rad += float(step @ PEN_AXIS_LOCAL)
            self._pen_rotation = rotation

    def turned_rad(self) -> dict[str, float]:
        if self.start_angles_rad is None:
            return {f: 0.0 for f in FINGERS}
        return {f: self.angles_rad[f] - self.start_angles_rad[f] for f in FINGERS}

    def verdict(self) -> Verdict:
        turned = self.turned_rad()
        data = {
            "mode": self.mode,
            "turned_rad": turned,
            "net_roller_force_n": list(self.net_roller_force_n),
            "pen_spin_rad": self.pen_spin_rad,
        }
        turns = ", ".join(f"{f} {v:+.3f} rad" for f, v in turned.items())
        if self.start_angles_rad is None:
            return Verdict(False, None, "the grip never closed on anything", data=data)
        if not self.pressed_at_end:
            return Verdict(False, None, f"let go before the end (rollers {turns})", data=data)
        smallest = min(abs(v) for v in turned.values())
        if self.mode == "grasping":
            largest = max(abs(v) for v in turned.values())
            ok = largest <= MODE_LOCKED_RAD
            why = f"rollers held still: {turns}" if ok else f"a roller was turned: {turns}"
            return Verdict(ok, None, why, data=data)
        if smallest <= MODE_TURNED_RAD:
            return Verdict(False, None, f"a roller barely turned: {turns}", data=data)
        if self.mode == "reactive":
            ok = turned["A"] * turned["B"] < 0
            why = "both gave way, surfaces moving together" if ok else "they turned one way"
            return Verdict(ok, None, f"{why}: {turns}", data=data)
        expected_rad = smallest * self.roller_radius_m / (self.pen_radius_m or math.inf)
        ok = abs(self.pen_spin_rad) >= MODE_ACTIVE_SHARE * expected_rad
        why = (
            f"the pen spun {abs(self.pen_spin_rad):.2f} rad of {expected_rad:.2f} rad rolled"
            f" ({turns})"
        )
        return Verdict(ok, None, why, data=data)


def roller_mode_scorer(tree, backend) -> RollerModeScorer:
    """The `roller_mode` scorer; the tree's blackboard names the mode (`roller_mode`)."""
    ground_truth_of(backend, "roller_mode")
    mode = tree.initial_blackboard.get("/roller_mode")
    if mode not in MODES:
        raise UsageError(
            f"scorer 'roller_mode' reads the tree's blackboard 'roller_mode': one of"
            f" {', '.join(MODES)}, got {mode!r}"
        )
    from trrg_bt.drivers.sim.backend import SimBackend
    from trrg_bt.drivers.sim.config import PenConfig

    if not isinstance(backend, SimBackend):
        raise UsageError("scorer 'roller_mode' needs the simulator (--backend sim)")
    pens = [o for o in backend.config.objects if isinstance(o, PenConfig)]
    if mode == "active" and not pens:
        raise UsageError("scorer 'roller_mode' judges the active mode on the 'pen' scene")
    pen_radius_m = pens[0].radius_m if pens else None
    return RollerModeScorer(mode, backend.config.hand.roller_radius_m, pen_radius_m)
