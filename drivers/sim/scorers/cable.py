"""The `cable_trace` scorer: did the hand trace the cable both ways, never dropping it and
never letting it go slack?

From the simulator's ground truth, sampled every `CABLE_SAMPLE_EVERY_TICKS` ticks: where
the rollers touch the cable, as arc length from its anchor; the span from the anchor to
that point; and the cable's pull on the rollers towards the anchor, its tension. Traced
towards the anchor is the most that arc length fell from any earlier sample to a later
one; away, the most it rose: each way is counted in whichever order the tree traces.
Success needs all of:

- each way at least `CABLE_TRACED_FRACTION` of the tree's `trace_distance_m` (arc length
  on the cable: where the cable is carried along with the hand, it is not traced);
- no spell of `CABLE_DROP_S` with neither roller on the cable;
- taut: the span never longer than the straight line from anchor to grasp by more than
  `CABLE_EXCESS_M` (a slack cable bows), and, while a `trace_cable` node runs, once the
  first has had `CABLE_TAKE_UP_S` to pull the cable taut, the tension below `CABLE_TAUT_N`
  for no more than `CABLE_SLACK_S` in all.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from trrg_bt.drivers.sim.config import CableConfig
from trrg_bt.errors import UsageError
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.runtime.scoring import SampledScorer, Verdict, ground_truth_of

CABLE_SAMPLE_EVERY_TICKS = 2
CABLE_TRACED_FRACTION = 0.9
CABLE_DROP_S = 0.2
CABLE_EXCESS_M = 0.003
CABLE_TAUT_N = 0.1
CABLE_TAKE_UP_S = 2.0
CABLE_SLACK_S = 0.5
CABLE_NODE_TYPE = "trace_cable"
CABLE_CONTACT = "flex"  # ground truth's name for a flex's side of a contact (truth.py)


class CableScorer(SampledScorer):
    """Traced `distance_m` towards the anchor and back along a cable anchored at `anchor_m`."""

    def __init__(self, anchor_m: np.ndarray, bodies: tuple[str, ...], distance_m: float):
        super().__init__(CABLE_SAMPLE_EVERY_TICKS)
        self.anchor_m, self.bodies, self.distance_m = anchor_m, bodies, distance_m
        self.start_s_m: float | None = None
        self.least_s_m = np.inf
        self.most_s_m = -np.inf
        self.towards_m = 0.0  # the largest fall of the arc length so far
        self.away_m = 0.0  # the largest rise
        self.max_excess_m = 0.0
        self.untouched_since_s: float | None = None
        self.dropped_at_s: float | None = None
        self.first_trace_s: float | None = None
        self.slack_s = 0.0
        self.least_tension_n = np.inf
        self.last_trace_s: float | None = None  # the last sample while a trace ran
        self._last_sample_s: float | None = None

    def sample(self, run) -> None:
        if self.dropped_at_s is not None:
            return
        truth = run.backend.ground_truth()
        touching = [
            np.asarray(c.position_m)
            for finger in FINGERS
            for c in truth.contacts_between(f"{finger}_roller", CABLE_CONTACT)
        ]
        if not touching:
            if self.untouched_since_s is None:
                self.untouched_since_s = truth.time_s
            elif truth.time_s - self.untouched_since_s >= CABLE_DROP_S:
                self.dropped_at_s = self.untouched_since_s
            return
        self.untouched_since_s = None
        points = np.vstack([self.anchor_m] + [truth.objects[b].position_m for b in self.bodies])
        grasp_m = np.mean(touching, axis=0)
        s_m = arc_length_at(points, grasp_m)  # the span's length, anchor to grasp
        chord_m = float(np.linalg.norm(grasp_m - self.anchor_m))
        self.max_excess_m = max(self.max_excess_m, s_m - chord_m)
        self._judge_tension(run, truth, (self.anchor_m - grasp_m) / max(chord_m, 1e-9))
        if self.start_s_m is None:
            self.start_s_m = s_m
        self.least_s_m = min(self.least_s_m, s_m)
        self.most_s_m = max(self.most_s_m, s_m)
        self.towards_m = max(self.towards_m, self.most_s_m - s_m)
        self.away_m = max(self.away_m, s_m - self.least_s_m)

    def _judge_tension(self, run, truth, towards_anchor: np.ndarray) -> None:
        """Add the time since the last sample to `slack_s` if the tension is low while a
        trace runs, past the take-up time (samples come only while the cable is touched, so
        a short gap in the touch counts with the low tension after it)."""
        previous_s, self._last_sample_s = self._last_sample_s, truth.time_s
        if not _trace_running(run):
            return
        self.last_trace_s = truth.time_s
        if self.first_trace_s is None:
            self.first_trace_s = truth.time_s
        if truth.time_s - self.first_trace_s < CABLE_TAKE_UP_S or previous_s is None:
            return
        tension_n = sum(float(towards_anchor @ truth.fingers[f].contact_force_n) for f in FINGERS)
        self.least_tension_n = min(self.least_tension_n, tension_n)
        if tension_n < CABLE_TAUT_N:
            self.slack_s += truth.time_s - previous_s

    def verdict(self) -> Verdict:
        if self.dropped_at_s is not None:
            return Verdict(False, None, f"dropped the cable at {self.dropped_at_s:.1f} s")
        if self.start_s_m is None:
            return Verdict(False, None, "the rollers never touched the cable")
        towards_m, away_m = self.towards_m, self.away_m
        least_n = self.least_tension_n if np.isfinite(self.least_tension_n) else 0.0
        summary = (
            f"traced {towards_m * 1000:.1f} mm towards the anchor and {away_m * 1000:.1f} mm"
            f" back (asked {self.distance_m * 1000:.0f} mm each way); tension at least"
            f" {least_n:.2f} N, below {CABLE_TAUT_N:g} N for {self.slack_s:.1f} s; span at most"
            f" {self.max_excess_m * 1000:.1f} mm longer than straight"
        )
        if self.max_excess_m > CABLE_EXCESS_M or self.slack_s > CABLE_SLACK_S:
            return Verdict(False, None, f"the cable went slack: {summary}")
        wanted_m = CABLE_TRACED_FRACTION * self.distance_m
        if towards_m < wanted_m or away_m < wanted_m:
            return Verdict(False, None, f"traced too little: {summary}")
        return Verdict(True, self.last_trace_s, summary)


def _trace_running(run) -> bool:
    return any(
        getattr(node.behaviour, "type_name", None) == CABLE_NODE_TYPE
        and node.behaviour.status == Status.RUNNING
        for node in run.tree.nodes
    )


def arc_length_at(points: np.ndarray, where: np.ndarray) -> float:
    """The arc length along the polyline `points` of its point nearest `where` (m)."""
    starts, ends = points[:-1], points[1:]
    segments = ends - starts
    lengths = np.linalg.norm(segments, axis=1)
    along = np.clip(
        np.einsum("ij,ij->i", where - starts, segments) / np.maximum(lengths**2, 1e-18), 0, 1
    )
    nearest = starts + along[:, None] * segments
    k = int(np.argmin(np.linalg.norm(nearest - where, axis=1)))
    return float(lengths[:k].sum() + along[k] * lengths[k])


def cable_trace_scorer(tree, backend) -> CableScorer:
    """The `cable_trace` scorer; the tree's blackboard gives the distance each way."""
    ground_truth_of(backend, "cable_trace")
    from trrg_bt.drivers.sim.backend import SimBackend

    cables = []
    if isinstance(backend, SimBackend):
        cables = [o for o in backend.config.objects if isinstance(o, CableConfig)]
    if not cables:
        raise UsageError("scorer 'cable_trace' needs the simulator's 'cable' scene")
    try:
        distance_m = float(tree.initial_blackboard["/trace_distance_m"])
    except (KeyError, TypeError, ValueError) as error:
        raise UsageError(
            "scorer 'cable_trace' reads the tree's blackboard: it needs 'trace_distance_m'"
            f" ({error})"
        ) from None
    bodies = tuple(b for b in backend.scene.object_bodies if b.startswith("cable_"))
    return CableScorer(np.asarray(cables[0].anchor_m, float), bodies, distance_m)
