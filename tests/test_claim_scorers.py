"""The scorers that check the paper's claims from ground truth (the pen's felt axis, the
ball's 2-D screw path, the cable traced both ways), each fed a scripted world that meets
the claim and one that misses it."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from py_trees.common import Status

from trrg_bt.drivers.sim.scorers.cable import CableScorer
from trrg_bt.drivers.sim.scorers.pen_axis import PenAxisScorer, line_angle_rad
from trrg_bt.drivers.sim.scorers.sphere_path import PlanePathScorer
from trrg_bt.hand_model.rotations import rotation_matrix, rotation_vector
from trrg_bt.hand_model.trajectory import PlanePath

DT_S = 0.02  # the scorers sample every 2 ticks at 100 Hz
IDENTITY_POSE = SimpleNamespace(position_m=(0.0, 0.0, 0.0), rotation_rad=(0.0, 0.0, 0.0))


def rotation_about(axis, angle_rad: float) -> np.ndarray:
    return rotation_matrix(np.asarray(axis, float) * angle_rad)


class HeldTruth:
    """A world where both rollers press on `body` and nothing else touches it."""

    def __init__(self, time_s: float, body: str, rotation: np.ndarray, position_m=(0, 0, 0)):
        self.time_s = time_s
        self.tcp_pose = IDENTITY_POSE
        self.objects = {body: SimpleNamespace(rotation=rotation, position_m=position_m)}

    def contacts_between(self, body: str, other: str):
        if other.endswith("_roller"):
            return [SimpleNamespace(normal_force_n=2.0)]
        return []


# --- pen_axis ---------------------------------------------------------------------------
def pen_run(felt_off_deg: float, swing_deg: float = 12.0, rate_rad_s: float = 6.0):
    """3.5 s of a pen spinning about its axis at `rate_rad_s` while the axis swings about
    the grasp axis; the node's felt axis is the true one plus `felt_off_deg`."""
    scorer = PenAxisScorer("pen", rate_rad_s, 3.0)
    board = {}
    node = SimpleNamespace(
        type_name="hold_contact_centred",
        status=Status.RUNNING,
        port_key=lambda port: "/object/axis_rad",
    )
    for k in range(176):
        t = k * DT_S
        swing_rad = math.radians(swing_deg) * math.sin(1.3 * t)
        # body z (the pen's axis) onto frame O's y, swung about x, spun about its own axis
        rotation = (
            rotation_about((1, 0, 0), swing_rad)
            @ rotation_about((1, 0, 0), -math.pi / 2)
            @ rotation_about((0, 0, 1), rate_rad_s * t)
        )
        truth = HeldTruth(t, "pen", rotation)
        board["/object/axis_rad"] = line_angle_rad(swing_rad + math.radians(felt_off_deg))
        run = SimpleNamespace(
            backend=SimpleNamespace(ground_truth=lambda truth=truth: truth),
            tree=SimpleNamespace(nodes=[SimpleNamespace(behaviour=node)]),
            context=SimpleNamespace(blackboard=SimpleNamespace(get=board.get)),
        )
        scorer.sample(run)
    return scorer.verdict()


def test_pen_axis_passes_a_felt_axis_on_the_true_one():
    verdict = pen_run(felt_off_deg=1.0)
    assert verdict.success, verdict.detail
    assert verdict.data["axis_error_deg_q95"] == pytest.approx(1.0, abs=0.05)


def test_pen_axis_fails_a_felt_axis_that_misses():
    verdict = pen_run(felt_off_deg=12.0)
    assert not verdict.success
    assert "axis misjudged" in verdict.detail


def test_pen_axis_compares_lines_not_directions():
    """A pen's axis has no direction: felt at 180 deg from the truth is on it."""
    assert pen_run(felt_off_deg=180.0).success
    assert line_angle_rad(math.radians(179.0)) == pytest.approx(math.radians(-1.0))


def test_pen_axis_still_wants_the_spin():
    verdict = pen_run(felt_off_deg=0.0, rate_rad_s=6.0 * 0.8)  # scorer commands 4.8: fine
    assert verdict.success
    scorer_slow = PenAxisScorer("pen", 6.0, 3.0)
    assert not scorer_slow.verdict().success  # nothing seen at all


# --- sphere_path ------------------------------------------------------------------------
PATH = PlanePath.through([[0.006, 0.0], [0.006, 0.004], [0.0, 0.004], [0.0, 0.0]], 0.003)


def ball_run(path_off_m=0.0, pitch_m_per_rad=0.008, command=0.008, slower=1.0, wiggle_m=0.0):
    """A ball that follows PATH (pushed `path_off_m` along y, off its second leg, for a
    while; swaying `wiggle_m` across its way at 2 Hz, without turning, as corrections
    towards the path do), turning about its way of travel at speed / `pitch_m_per_rad`."""
    scorer = PlanePathScorer("sphere", PATH, command)
    node = SimpleNamespace(type_name="screw_along_path", status=Status.RUNNING)
    root = SimpleNamespace(status=Status.RUNNING)
    rotation = np.eye(3)
    n = int(slower * PATH.duration_s / 0.01) + 20
    for tick in range(n):
        t = tick * 0.01
        if t > slower * PATH.duration_s:
            node.status = Status.SUCCESS
        y, z = PATH.position_m(t / slower)
        if 0.3 * PATH.duration_s < t / slower < 0.5 * PATH.duration_s:
            y += path_off_m
        vy, vz = (c / slower for c in PATH.velocity_m_s(t / slower))
        speed = math.hypot(vy, vz)
        if speed > 0:
            sway_m = wiggle_m * math.sin(2 * math.pi * 2.0 * t)
            y, z = y - sway_m * vz / speed, z + sway_m * vy / speed
        if math.isfinite(pitch_m_per_rad):
            turn = np.array([0.0, vy, vz]) / pitch_m_per_rad * 0.01
            rotation = rotation_matrix(turn) @ rotation
        truth = HeldTruth(t, "sphere", rotation, position_m=(0.0, y, z))
        run = SimpleNamespace(
            tick=tick,
            now_s=t,
            backend=SimpleNamespace(ground_truth=lambda truth=truth: truth),
            tree=SimpleNamespace(nodes=[SimpleNamespace(behaviour=node)], root=root),
            config=SimpleNamespace(max_ticks=None, timeout_s=None),
        )
        scorer.on_tick(run)
    return scorer.verdict()


def test_sphere_path_passes_the_commanded_path_and_pitch():
    verdict = ball_run()
    assert verdict.success, verdict.detail
    assert verdict.data["pitch_m_per_rad"] == pytest.approx(0.008, rel=0.03)
    assert verdict.data["path_error_max_m"] < 2e-4


def test_sphere_path_judges_the_path_by_its_shape_not_its_timetable():
    """The node holds the path while its pivots turn: a ball behind time, on the path, is
    on it."""
    verdict = ball_run(slower=1.4)
    assert verdict.success, verdict.detail


def test_sphere_path_counts_travel_along_the_way_not_across_it():
    """A ball swaying 0.2 mm across its way (2.5 mm/s at 2 Hz, against 3 mm/s along it)
    has travelled a fifth further, but advanced and turned as commanded: its screw's
    pitch is the commanded one."""
    verdict = ball_run(wiggle_m=0.0002)
    assert verdict.success, verdict.detail
    assert verdict.data["pitch_m_per_rad"] == pytest.approx(0.008, rel=0.03)


def test_sphere_path_fails_a_ball_off_the_path():
    verdict = ball_run(path_off_m=0.004)
    assert not verdict.success and "off the path" in verdict.detail


def test_sphere_path_fails_a_wrong_pitch_and_a_turn_while_sliding():
    verdict = ball_run(pitch_m_per_rad=0.004)
    assert not verdict.success and "wrong pitch" in verdict.detail
    assert ball_run(pitch_m_per_rad=math.inf, command=math.inf).success
    verdict = ball_run(pitch_m_per_rad=0.008, command=math.inf)
    assert not verdict.success and "turned while sliding" in verdict.detail


def test_a_plane_path_goes_leg_by_leg_at_its_speed():
    assert PATH.length_m == pytest.approx(0.02)
    assert PATH.duration_s == pytest.approx(0.02 / 0.003)
    assert PATH.position_m(1.0) == pytest.approx((0.003, 0.0))
    assert PATH.position_m(3.0) == pytest.approx((0.006, 0.003))
    assert PATH.velocity_m_s(3.0) == pytest.approx((0.0, 0.003))
    assert PATH.position_m(100.0) == (0.0, 0.0) and PATH.velocity_m_s(100.0) == (0.0, 0.0)
    with pytest.raises(ValueError, match="pairs of numbers"):
        PlanePath.through([0.01, 0.02], 0.003)
    assert rotation_vector(np.eye(3)) == pytest.approx(np.zeros(3))


# --- cable_trace: both directions, in either order --------------------------------------
def cable_score(arc_m) -> object:
    """Feed a trace whose grasp sits `arc_m(t)` from the anchor along a straight cable."""
    scorer = CableScorer(
        np.array([0.0, -0.1, 0.0]), tuple(f"cable_{i}" for i in range(1, 17)), 0.05
    )
    trace = SimpleNamespace(
        behaviour=SimpleNamespace(type_name="trace_cable", status=Status.RUNNING)
    )
    for k in range(501):
        t = k * DT_S
        grasp_y = -0.1 + arc_m(t)
        truth = SimpleNamespace(
            time_s=t,
            objects={
                f"cable_{i}": SimpleNamespace(position_m=(0.0, -0.1 + 0.01 * i, 0.0))
                for i in range(1, 17)
            },
            fingers={f: SimpleNamespace(contact_force_n=(0.0, -0.25, 0.0)) for f in "AB"},
            contacts_between=lambda a, b, y=grasp_y: [SimpleNamespace(position_m=(0.0, y, 0.0))],
        )
        run = SimpleNamespace(
            backend=SimpleNamespace(ground_truth=lambda truth=truth: truth),
            tree=SimpleNamespace(nodes=[trace]),
        )
        scorer.sample(run)
    return scorer.verdict()


def test_the_cable_traced_away_first_then_towards_counts_both_ways():
    away_first = cable_score(lambda t: 0.1 + (0.01 * t if t <= 5.0 else 0.05 - 0.01 * (t - 5.0)))
    assert away_first.success, away_first.detail
    assert "traced 50.0 mm towards the anchor and 50.0 mm back" in away_first.detail


def test_the_cable_traced_one_way_only_fails():
    towards_only = cable_score(lambda t: 0.1 - 0.01 * min(t, 5.0))
    assert not towards_only.success and "traced too little" in towards_only.detail
    away_only = cable_score(lambda t: 0.05 + 0.01 * min(t, 5.0))
    assert not away_only.success and "traced too little" in away_only.detail
