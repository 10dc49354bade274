"""The `pen_rotate` and `planar_reorient` scorers: did the object spin (at the commanded
rate, or for the commanded turns), and stay in the hand?

From the simulator's ground truth, sampled every `SPIN_SAMPLE_EVERY_TICKS` ticks:

- **rate**: the pen's turn about its own long axis between samples, over windows of
  `SPIN_WINDOW_S`; the spin has started at the first window turning faster than half the
  command. From `SPIN_SETTLE_S` after that, every window of the next `spin_duration_s -
  SPIN_SETTLE_S - SPIN_WINDOW_S` (the tree's own figures, read from its blackboard) must
  be within `SPIN_RATE_TOLERANCE` of the command.
- **held**: at every sample from the spin's start to the run's end, both rollers press on
  the pen with at least `SPIN_MIN_ROLLER_FORCE_N` and it touches neither its posts nor
  the table.

Time to success is when the last window needed closed.

`planar_reorient` judges turns, not rate: from the spin's start to the run's end the disc
(its faces across the rollers' axes: its body y) must turn `spin_turns` times (the tree's
blackboard) while held as above.
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.errors import UsageError
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_vector
from trrg_bt.runtime.scoring import SampledScorer, Verdict, ground_truth_of

SPIN_SAMPLE_EVERY_TICKS = 2  # 50 Hz at 100 Hz ticks: a fifth of a radian at 10 rad/s
SPIN_WINDOW_S = 0.5
SPIN_SETTLE_S = 0.5  # after the spin starts, before its rate is judged
SPIN_RATE_TOLERANCE = 0.10  # of the commanded rate
SPIN_MIN_ROLLER_FORCE_N = 0.2
SPIN_LOST_S = 0.2  # a roller without the pen this long has lost it (contacts flicker)
PEN_AXIS_LOCAL = np.array([0.0, 0.0, 1.0])  # the capsule's long axis in its body frame
DISC_AXIS_LOCAL = np.array([0.0, 1.0, 0.0])  # a planar object's thickness, in its body frame
PLANAR_BODIES = ("ellipse", "irregular_a", "irregular_b")


class SpinScorer(SampledScorer):
    """`body` spun about its own `axis_local` at `rate_rad_s` for `duration_s` while held;
    with `min_turns`, instead, turned that many times while held."""

    def __init__(
        self,
        body: str,
        rate_rad_s: float,
        duration_s: float,
        axis_local: np.ndarray = PEN_AXIS_LOCAL,
        every_ticks: int = SPIN_SAMPLE_EVERY_TICKS,
        min_turns: float | None = None,
    ):
        super().__init__(every_ticks)
        self.body, self.axis_local = body, np.asarray(axis_local, float)
        self.rate_rad_s, self.duration_s = abs(rate_rad_s), duration_s
        self.min_turns = min_turns
        self.supports = (f"{body}_post", "table")
        self.turned_rad = 0.0  # since the spin started
        self._previous: tuple[float, np.ndarray] | None = None
        self._window_start_s: float | None = None
        self._window_turn_rad = 0.0
        self.window_rates: list[tuple[float, float]] = []  # (window end, rate rad/s)
        self._started_s: float | None = None
        self._dropped: str | None = None
        self._loose_since_s: dict[str, float] = {}  # finger -> first sample without the pen

    def sample(self, run) -> None:
        truth = run.backend.ground_truth()
        rotation = truth.objects[self.body].rotation
        if self._previous is not None:
            previous_s, previous_rotation = self._previous
            if self._window_start_s is None:
                self._window_start_s = previous_s
            turn = float(rotation_vector(previous_rotation.T @ rotation) @ self.axis_local)
            self._window_turn_rad += turn
            if self._started_s is not None and self._dropped is None:
                self.turned_rad += turn
            span_s = truth.time_s - self._window_start_s
            if span_s >= SPIN_WINDOW_S - 1e-9:
                rate = abs(self._window_turn_rad) / span_s
                self.window_rates.append((truth.time_s, rate))
                self._window_start_s, self._window_turn_rad = truth.time_s, 0.0
                if self._started_s is None and rate > self.rate_rad_s / 2:
                    self._started_s = truth.time_s - span_s
        self._previous = (truth.time_s, rotation)
        if self._started_s is not None and self._dropped is None:
            problem = self._held_problem(truth)
            if problem:
                self._dropped = f"at t={truth.time_s:.2f} s {problem}"

    def _held_problem(self, truth) -> str | None:
        for finger in FINGERS:
            force = sum(
                c.normal_force_n for c in truth.contacts_between(self.body, f"{finger}_roller")
            )
            if force >= SPIN_MIN_ROLLER_FORCE_N:
                self._loose_since_s.pop(finger, None)
                continue
            since_s = self._loose_since_s.setdefault(finger, truth.time_s)
            if truth.time_s - since_s >= SPIN_LOST_S - 1e-9:
                return f"roller {finger} lost the {self.body} for {SPIN_LOST_S:g} s"
        for prefix in self.supports:
            if truth.contacts_between(self.body, prefix + "*"):
                return f"the {self.body} is resting on {prefix.replace('_', ' ')}"
        return None

    def rate_figures(self, judged: list[tuple[float, float]]) -> dict[str, float]:
        """The judged windows' mean rate and their RMS error from the command (relative)."""
        if not judged:
            return {}
        rates = np.array([r for _, r in judged])
        return {
            "rate_mean_rad_s": float(np.mean(rates)),
            "rate_rms_error": float(np.sqrt(np.mean((rates / self.rate_rad_s - 1.0) ** 2))),
        }

    def verdict(self) -> Verdict:
        if self._started_s is None:
            best = max((r for _, r in self.window_rates), default=0.0)
            return Verdict(False, None, f"never spun (fastest {best:.2f} rad/s)")
        if self._dropped:
            turns = abs(self.turned_rad) / (2 * math.pi)
            return Verdict(False, None, f"dropped after {turns:.1f} turns: {self._dropped}")
        judged_from = self._started_s + SPIN_SETTLE_S
        judged_to = self._started_s + self.duration_s - SPIN_WINDOW_S
        judged = [
            (t, r) for t, r in self.window_rates if judged_from + SPIN_WINDOW_S <= t <= judged_to
        ]
        if self.min_turns is not None:
            turns = abs(self.turned_rad) / (2 * math.pi)
            data = {"turns": turns, **self.rate_figures(judged)}
            if turns < self.min_turns:
                return Verdict(False, None, f"only {turns:.1f} of {self.min_turns:g} turns", data)
            return Verdict(True, self.window_rates[-1][0], f"{turns:.1f} turns, held", data)
        needed = max(1, math.floor((judged_to - judged_from) / SPIN_WINDOW_S) - 1)
        if len(judged) < needed:
            return Verdict(False, None, f"spun for too short a time ({len(judged)} windows)")
        rates = np.array([r for _, r in judged])
        errors = np.abs(rates - self.rate_rad_s) / self.rate_rad_s
        mean = float(np.mean(rates))
        if np.max(errors) > SPIN_RATE_TOLERANCE:
            worst = float(rates[np.argmax(errors)])
            return Verdict(
                False,
                None,
                f"rate off: {worst:.2f} rad/s in one window (command {self.rate_rad_s:g},"
                f" mean {mean:.2f})",
            )
        return Verdict(
            True, judged[-1][0], f"spun at {mean:.2f} rad/s (command {self.rate_rad_s:g}), held"
        )


def pen_rotate_scorer(tree, backend) -> SpinScorer:
    """The `pen_rotate` scorer: the tree's blackboard names the commanded spin
    (`spin_rad_s`, its y part is about the pen's axis) and its `spin_duration_s`."""
    ground_truth_of(backend, "pen_rotate")
    board = tree.initial_blackboard
    try:
        rate = float(np.asarray(board["/spin_rad_s"], float)[1])
        duration_s = float(board["/spin_duration_s"])
    except (KeyError, TypeError, IndexError, ValueError):
        raise UsageError(
            "scorer 'pen_rotate' reads the commanded spin from the tree's blackboard:"
            " it needs 'spin_rad_s' (x y z, rad/s) and 'spin_duration_s'"
        ) from None
    from trrg_bt.drivers.sim.backend import SimBackend

    if not isinstance(backend, SimBackend) or "pen" not in backend.scene.object_bodies:
        raise UsageError("scorer 'pen_rotate' needs the simulator's 'pen' scene (--backend sim)")
    return SpinScorer("pen", rate, duration_s)


def planar_reorient_scorer(tree, backend) -> SpinScorer:
    """The `planar_reorient` scorer: `spin_turns` turns of the scene's disc, held."""
    ground_truth_of(backend, "planar_reorient")
    from trrg_bt.drivers.sim.backend import SimBackend

    bodies = backend.scene.object_bodies if isinstance(backend, SimBackend) else ()
    disc = next((b for b in PLANAR_BODIES if b in bodies), None)
    if disc is None:
        raise UsageError(
            "scorer 'planar_reorient' needs one of the simulator's planar scenes"
            " (planar_ellipse, planar_irregular_a, planar_irregular_b)"
        )
    board = tree.initial_blackboard
    try:
        rate = float(np.asarray(board["/spin_rad_s"], float)[1])
        turns = float(board["/spin_turns"])
        duration_s = float(board["/spin_duration_s"])
    except (KeyError, TypeError, IndexError, ValueError):
        raise UsageError(
            "scorer 'planar_reorient' reads the tree's blackboard: it needs 'spin_rad_s',"
            " 'spin_duration_s' and 'spin_turns'"
        ) from None
    return SpinScorer(disc, rate, duration_s, DISC_AXIS_LOCAL, min_turns=turns)
