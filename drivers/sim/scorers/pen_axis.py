"""The `pen_axis` scorer: is the pen's long axis, as the tree felt it, where the pen truly
lies, while it spins at the commanded rate and stays in the hand?

The paper estimates the pen's orientation from the contact's principal axis. The spinning
node (`hold_contact_centred`) publishes its felt long axis as an angle about frame O's x
(the grasp axis) from its y on its `object_axis_rad` output; the simulator knows the pen's
axis (its capsule's z). From `PEN_AXIS_SETTLE_S` after the node starts until it ends,
every `SPIN_SAMPLE_EVERY_TICKS` ticks, the angle between the two lines in the plane
between the rollers is taken. Success: the `pen_rotate` verdict (the rate and the hold),
and the angle within `PEN_AXIS_TOLERANCE_DEG` at `PEN_AXIS_QUANTILE` of the samples: a
frame or two as the pen bounces between the rollers may be further off (18.6 deg at worst
on seed 0, against 1.4 deg median and 4.2 deg at 95 %).
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from trrg_bt.drivers.sim.scorers.spin import PEN_AXIS_LOCAL, SpinScorer, pen_rotate_scorer
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.runtime.scoring import Verdict

PEN_AXIS_NODE_TYPE = "hold_contact_centred"
PEN_AXIS_PORT = "object_axis_rad"
PEN_AXIS_SETTLE_S = 0.5  # after the node starts: the first frames of the grasped pen
PEN_AXIS_TOLERANCE_DEG = 5.0
PEN_AXIS_QUANTILE = 0.95


class PenAxisScorer(SpinScorer):
    """`pen_rotate`'s judgement, and the felt long axis against the pen's true one."""

    def __init__(self, body: str, rate_rad_s: float, duration_s: float):
        super().__init__(body, rate_rad_s, duration_s)
        self.axis_errors_deg: list[float] = []
        self._node_started_s: float | None = None

    def sample(self, run) -> None:
        super().sample(run)
        node = _spin_node(run)
        if node is None or node.status != Status.RUNNING:
            return
        truth = run.backend.ground_truth()
        if self._node_started_s is None:
            self._node_started_s = truth.time_s
        if truth.time_s - self._node_started_s < PEN_AXIS_SETTLE_S:
            return
        felt_rad = run.context.blackboard.get(node.port_key(PEN_AXIS_PORT))
        if felt_rad is None:
            return
        tool = rotation_matrix(truth.tcp_pose.rotation_rad)
        axis_o = tool.T @ (truth.objects[self.body].rotation @ PEN_AXIS_LOCAL)
        true_rad = math.atan2(axis_o[2], axis_o[1])
        self.axis_errors_deg.append(abs(math.degrees(line_angle_rad(felt_rad - true_rad))))

    def verdict(self) -> Verdict:
        spun = super().verdict()
        if not self.axis_errors_deg:
            return Verdict(False, None, f"the felt axis was never published; {spun.detail}")
        errors = np.array(self.axis_errors_deg)
        typical = float(np.quantile(errors, PEN_AXIS_QUANTILE))
        worst = float(np.max(errors))
        summary = (
            f"felt axis off the true one by {typical:.1f} deg at {PEN_AXIS_QUANTILE:.0%} of"
            f" {errors.size} samples (median {float(np.median(errors)):.1f}, worst"
            f" {worst:.1f}; allowed {PEN_AXIS_TOLERANCE_DEG:g})"
        )
        data = {
            "axis_error_deg_median": float(np.median(errors)),
            "axis_error_deg_q95": typical,
            "axis_error_deg_max": worst,
        }
        if typical > PEN_AXIS_TOLERANCE_DEG:
            return Verdict(False, None, f"axis misjudged: {summary}; {spun.detail}", data)
        if not spun.success:
            return Verdict(False, None, f"{spun.detail}; {summary}", data)
        return Verdict(True, spun.time_to_success_s, f"{spun.detail}; {summary}", data)


def line_angle_rad(angle_rad: float) -> float:
    """The angle between two undirected lines `angle_rad` apart, within [-90, 90) deg."""
    return (angle_rad + math.pi / 2) % math.pi - math.pi / 2


def _spin_node(run):
    for node in run.tree.nodes:
        if getattr(node.behaviour, "type_name", None) == PEN_AXIS_NODE_TYPE:
            return node.behaviour
    return None


def pen_axis_scorer(tree, backend) -> PenAxisScorer:
    """The `pen_axis` scorer: `pen_rotate`'s set-up (the tree's `spin_rad_s` and
    `spin_duration_s`, the simulator's pen scene) and the felt axis judged as well."""
    spin = pen_rotate_scorer(tree, backend)
    return PenAxisScorer(spin.body, spin.rate_rad_s, spin.duration_s)
