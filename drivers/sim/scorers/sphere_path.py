"""The `sphere_path` scorer: did the ball follow the commanded path in the plane of the
rollers' axes and the fingers, turning about its way of travel with the commanded pitch,
and stay in the hand?

From the simulator's ground truth, every `SCREW_SAMPLE_EVERY_TICKS` ticks while the tree's
`screw_along_path` node runs: the ball's centre in the tool's (y, z) from where it was
when the node started, against the same `PlanePath` the node follows (the tree's
`path_waypoints_m` and `path_speed_m_s`). The path is judged by its shape, not its
timetable (the node holds the path while its pivots turn at a corner): the path error is
the distance to the nearest point of its legs. The pitch is the distance travelled along
the way of the leg nearest the ball per radian turned about that way: motion across the
way (the node's corrections towards the path) neither advances nor turns a screw, as the
1-D `sphere_screw` scorer counts only travel along its axis. Success: the path error never above
`PATH_MAX_ERROR_M`, the ball within `PATH_END_ERROR_M` of the last waypoint when the node
ends, the pitch within `SCREW_PITCH_TOLERANCE` of `path_pitch_m_per_rad` (an infinite
pitch: turned less than `SCREW_PITCH_TOLERANCE` rad in all), and both rollers on the ball
at the end, which rests on nothing else.
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.drivers.sim.scorers.node_window import (
    NodeWindowScorer,
    pitch_problem,
    sphere_screw_setup,
)
from trrg_bt.drivers.sim.scorers.screw import (
    SCREW_PITCH_TOLERANCE,
    SCREW_SAMPLE_EVERY_TICKS,
    held_problem,
)
from trrg_bt.hand_model.rotations import rotation_matrix, rotation_vector
from trrg_bt.hand_model.trajectory import PlanePath
from trrg_bt.runtime.scoring import Verdict

PATH_MAX_ERROR_M = 0.003  # corners swing the pivots, rolling a little off the way meanwhile
PATH_END_ERROR_M = 0.0015
PATH_NODE_TYPE = "screw_along_path"


class PlanePathScorer(NodeWindowScorer):
    """`body` moved along `path` (tool y, z) with `pitch_m_per_rad` while the node ran."""

    node_type = PATH_NODE_TYPE

    def __init__(self, body: str, path: PlanePath, pitch_m_per_rad: float):
        super().__init__(SCREW_SAMPLE_EVERY_TICKS)
        self.body, self.path, self.pitch_m_per_rad = body, path, pitch_m_per_rad
        self._start_yz_m = np.zeros(2)
        self._previous: tuple[np.ndarray, np.ndarray] | None = None  # rotation, (y, z)
        self.turn_rad = 0.0  # about the way of travel, both ways counted
        self.travel_m = 0.0  # along the way of travel, both ways counted
        self.max_error_m = 0.0
        self.end_error_m: float | None = None
        self.held_at_end = ""

    def sample(self, run) -> None:
        if self.started_s is None:
            return
        truth = run.backend.ground_truth()
        body = truth.objects[self.body]
        tool = rotation_matrix(truth.tcp_pose.rotation_rad)
        offset = tool.T @ (np.asarray(body.position_m) - np.asarray(truth.tcp_pose.position_m))
        yz_m = offset[1:]
        if self._previous is None:
            self._start_yz_m = yz_m
        moved = yz_m - self._start_yz_m
        error_m, way = nearest_on_path(self.path, moved)
        if self._previous is not None:
            previous_rotation, previous_yz_m = self._previous
            way_world = tool @ np.array([0.0, way[0], way[1]])
            turn_world = rotation_vector(body.rotation @ previous_rotation.T)
            self.turn_rad += abs(float(way_world @ turn_world))
            self.travel_m += abs(float((yz_m - previous_yz_m) @ way))
        self._previous = (body.rotation, yz_m)
        if self.ended_s is None:
            self.max_error_m = max(self.max_error_m, error_m)
        elif self.end_error_m is None:
            self.end_error_m = float(np.hypot(*(moved - np.array(self.path.points_m[-1]))))
            self.held_at_end = held_problem(truth, self.body)

    def verdict(self) -> Verdict:
        unfinished = self.window_problem(self.end_error_m is not None)
        if unfinished:
            return unfinished
        pitch = self.travel_m / self.turn_rad if self.turn_rad else math.inf
        summary = (
            f"path error max {self.max_error_m * 1000:.2f} mm, end {self.end_error_m * 1000:.2f}"
            f" mm, travelled {self.travel_m * 1000:.1f} mm (path {self.path.length_m * 1000:.1f}),"
            f" pitch {pitch * 1000:.2f} mm/rad (command {self.pitch_m_per_rad * 1000:g})"
        )
        data = {
            "path_error_max_m": self.max_error_m,
            "path_error_end_m": self.end_error_m,
            "pitch_m_per_rad": pitch,
            "turn_rad": self.turn_rad,
        }
        if self.held_at_end:
            return Verdict(False, None, f"dropped: {self.held_at_end}; {summary}", data)
        if self.max_error_m > PATH_MAX_ERROR_M or self.end_error_m > PATH_END_ERROR_M:
            return Verdict(False, None, f"off the path: {summary}", data)
        problem = pitch_problem(pitch, self.pitch_m_per_rad, self.turn_rad, SCREW_PITCH_TOLERANCE)
        if problem:
            return Verdict(False, None, f"{problem}: {summary}", data)
        return Verdict(True, self.ended_s, summary, data)


def nearest_on_path(path: PlanePath, point_m: np.ndarray) -> tuple[float, np.ndarray]:
    """The distance (m) from `point_m` to the nearest leg of `path`, and that leg's unit
    direction."""
    best = (math.inf, np.zeros(2))
    points = np.array(path.points_m)
    for a, b in zip(points[:-1], points[1:], strict=True):
        leg = b - a
        length_m = float(np.hypot(*leg))
        if length_m == 0.0:
            continue
        share = min(1.0, max(0.0, float((point_m - a) @ leg) / length_m**2))
        distance_m = float(np.hypot(*(point_m - (a + share * leg))))
        if distance_m < best[0]:
            best = (distance_m, leg / length_m)
    return best


def sphere_path_scorer(tree, backend) -> PlanePathScorer:
    """The `sphere_path` scorer; the tree's blackboard gives the path and the pitch."""
    path, pitch = sphere_screw_setup(
        tree, backend, "sphere_path", "path", PlanePath, " ([[y, z], ...] m)"
    )
    return PlanePathScorer("sphere", path, pitch)
