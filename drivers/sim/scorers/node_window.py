"""Scorers that judge what happened while one node of the tree ran.

The screw scorers follow the object from the tick their node starts running to the tick it
stops: `NodeWindowScorer` finds that window (the first node of `node_type` in the tree),
samples the world at both of its ends and says so when the tree never ran the node or the
run ended inside it.
"""

from __future__ import annotations

import math

from py_trees.common import Status

from trrg_bt.errors import UsageError
from trrg_bt.runtime.scoring import SampledScorer, Verdict, ground_truth_of


class NodeWindowScorer(SampledScorer):
    """Samples between the start and the end of the first `node_type` node in the tree.

    Subclasses implement `sample(run)`, which sees `started_s` set from the first sample on
    and `ended_s` set for the last.
    """

    node_type = ""

    def __init__(self, every_ticks: int):
        super().__init__(every_ticks)
        self.started_s: float | None = None
        self.ended_s: float | None = None

    def on_tick(self, run) -> None:
        status = self._node_status(run)
        if self.started_s is None and status == Status.RUNNING:
            self.started_s = run.now_s
            self._take(run)
        elif self.started_s is not None and self.ended_s is None and status != Status.RUNNING:
            self.ended_s = run.now_s
            self._take(run)
        super().on_tick(run)

    def _node_status(self, run) -> Status | None:
        for node in run.tree.nodes:
            if getattr(node.behaviour, "type_name", None) == self.node_type:
                return node.behaviour.status
        return None

    def window_problem(self, finished: bool) -> Verdict | None:
        """A failed verdict if the node never ran or never finished (`finished`: the
        subclass took its end sample), else None."""
        if self.started_s is None:
            return Verdict(False, None, f"the tree never ran {self.node_type}")
        if self.ended_s is None or not finished:
            return Verdict(False, None, f"{self.node_type} never finished")
        return None


def pitch_problem(
    pitch_m_per_rad: float, commanded_m_per_rad: float, turn_rad: float, tolerance: float
) -> str:
    """Why a measured pitch misses the commanded one ('' when it does not). An infinite
    command means sliding without turning: at most `tolerance` rad turned in all."""
    if math.isfinite(commanded_m_per_rad):
        if abs(pitch_m_per_rad - commanded_m_per_rad) > tolerance * commanded_m_per_rad:
            return "wrong pitch"
    elif turn_rad > tolerance:
        return "turned while sliding"
    return ""


def sphere_screw_setup(tree, backend, scorer: str, prefix: str, path_type, form: str = ""):
    """(path, pitch) for a screw scorer of the 'sphere' scene, read from the tree's
    blackboard: `<prefix>_waypoints_m` (written as `form` says), `<prefix>_speed_m_s` and
    `<prefix>_pitch_m_per_rad`; `path_type.through` makes the path."""
    ground_truth_of(backend, scorer)
    from trrg_bt.drivers.sim.backend import SimBackend

    if not isinstance(backend, SimBackend) or "sphere" not in backend.scene.object_bodies:
        raise UsageError(f"scorer '{scorer}' needs the simulator's 'sphere' scene")
    board = tree.initial_blackboard
    try:
        path = path_type.through(board[f"/{prefix}_waypoints_m"], board[f"/{prefix}_speed_m_s"])
        pitch = float(board[f"/{prefix}_pitch_m_per_rad"])
    except (KeyError, TypeError, ValueError) as error:
        raise UsageError(
            f"scorer '{scorer}' reads the tree's blackboard: it needs '{prefix}_waypoints_m'"
            f"{form}, '{prefix}_speed_m_s' and '{prefix}_pitch_m_per_rad' ({error})"
        ) from None
    return path, pitch
