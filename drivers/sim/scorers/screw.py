"""The `sphere_screw` scorer: did the ball follow the commanded path along the rollers' axes,
turning with the commanded pitch, and stay in the hand?

From the simulator's ground truth: the ball's centre along the tool's y (the rollers' axes
at pivot 0) from where it was when the tree's `screw_object` node started, against the
same `WaypointPath` the node follows (the tree's `screw_waypoints_m` and `screw_speed_m_s`),
sampled every `SCREW_SAMPLE_EVERY_TICKS` ticks while the node runs. Success: the error
never above `SCREW_MAX_ERROR_M`, the ball within `SCREW_END_ERROR_M` of the last waypoint
when the node ends, the pitch (distance travelled per radian turned about the same axis)
within `SCREW_PITCH_TOLERANCE` of `screw_pitch_m_per_rad`, and both rollers still on the
ball at the end, which rests on nothing else.
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.drivers.sim.scorers.node_window import (
    NodeWindowScorer,
    pitch_problem,
    sphere_screw_setup,
)
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_matrix, rotation_vector
from trrg_bt.hand_model.trajectory import WaypointPath
from trrg_bt.runtime.scoring import Verdict

SCREW_SAMPLE_EVERY_TICKS = 2
SCREW_MAX_ERROR_M = 0.002
SCREW_END_ERROR_M = 0.001
SCREW_PITCH_TOLERANCE = 0.15
SCREW_MIN_ROLLER_FORCE_N = 0.2
SCREW_NODE_TYPE = "screw_object"
TOOL_Y = np.array([0.0, 1.0, 0.0])


class ScrewScorer(NodeWindowScorer):
    """`body` moved along `path` (tool y) with `pitch_m_per_rad` while a screw node ran."""

    node_type = SCREW_NODE_TYPE

    def __init__(self, body: str, path: WaypointPath, pitch_m_per_rad: float):
        super().__init__(SCREW_SAMPLE_EVERY_TICKS)
        self.body, self.path, self.pitch_m_per_rad = body, path, pitch_m_per_rad
        self._start_y_m = 0.0
        self._previous_rotation: np.ndarray | None = None
        self.turn_rad = 0.0  # turned about tool y, both ways counted
        self.travel_m = 0.0  # travelled along it, both ways counted
        self._previous_y_m = 0.0
        self.max_error_m = 0.0
        self.end_error_m: float | None = None
        self.held_at_end = ""

    def sample(self, run) -> None:
        if self.started_s is None:
            return
        truth = run.backend.ground_truth()
        body = truth.objects[self.body]
        tool = rotation_matrix(truth.tcp_pose.rotation_rad)
        y_m = float(
            (tool.T @ (np.asarray(body.position_m) - np.asarray(truth.tcp_pose.position_m)))[1]
        )
        if self._previous_rotation is None:
            self._start_y_m, self._previous_y_m = y_m, y_m
        else:
            turn_world = rotation_vector(body.rotation @ self._previous_rotation.T)
            self.turn_rad += abs(float((tool @ TOOL_Y) @ turn_world))
            self.travel_m += abs(y_m - self._previous_y_m)
        self._previous_rotation, self._previous_y_m = body.rotation, y_m
        moved_m = y_m - self._start_y_m
        if self.ended_s is None:
            wanted_m = self.path.position_m(truth.time_s - self.started_s)
            self.max_error_m = max(self.max_error_m, abs(moved_m - wanted_m))
        elif self.end_error_m is None:
            self.end_error_m = abs(moved_m - self.path.waypoints_m[-1])
            self.held_at_end = held_problem(truth, self.body)

    def verdict(self) -> Verdict:
        unfinished = self.window_problem(self.end_error_m is not None)
        if unfinished:
            return unfinished
        if self.held_at_end:
            return Verdict(False, None, f"dropped: {self.held_at_end}")
        pitch = self.travel_m / self.turn_rad if self.turn_rad else math.inf
        summary = (
            f"path error max {self.max_error_m * 1000:.2f} mm, end {self.end_error_m * 1000:.2f}"
            f" mm, pitch {pitch * 1000:.2f} mm/rad (command {self.pitch_m_per_rad * 1000:g})"
        )
        if self.max_error_m > SCREW_MAX_ERROR_M or self.end_error_m > SCREW_END_ERROR_M:
            return Verdict(False, None, f"off the path: {summary}")
        problem = pitch_problem(pitch, self.pitch_m_per_rad, self.turn_rad, SCREW_PITCH_TOLERANCE)
        if problem:
            return Verdict(False, None, f"{problem}: {summary}")
        return Verdict(True, self.ended_s, summary)


def held_problem(truth, body: str) -> str:
    for finger in FINGERS:
        force_n = sum(c.normal_force_n for c in truth.contacts_between(body, f"{finger}_roller"))
        if force_n < SCREW_MIN_ROLLER_FORCE_N:
            return f"roller {finger} no longer on the {body} ({force_n:.2f} N)"
    for support in ("sphere_post*", "table"):
        if truth.contacts_between(body, support):
            return f"the {body} rests on {support.rstrip('*')}"
    return ""


def sphere_screw_scorer(tree, backend) -> ScrewScorer:
    """The `sphere_screw` scorer; the tree's blackboard gives the path and the pitch."""
    path, pitch = sphere_screw_setup(tree, backend, "sphere_screw", "screw", WaypointPath)
    return ScrewScorer("sphere", path, pitch)
