"""set_object_twist and hold_contact_centred: the twist each commands, the contact they feel,
and on the simulator, the pen they spin."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from py_trees.common import Status

from trrg_bt.drivers.sim.harness import make_sim
from trrg_bt.hal.hand import FingerState, HandState
from trrg_bt.hal.tactile_frame import TactileFrame
from trrg_bt.hand_model.contact_kinematics import FingerContact, finger_commands
from trrg_bt.hand_model.rotations import rotation_vector
from trrg_bt.plugins.controllers import PICentringLoop
from trrg_bt.plugins.object_motion import (
    HoldContactCentred,
    SetObjectTwist,
    contact_offset_m,
    felt_axis_angle_rad,
)
from trrg_bt.plugins.screwing import ScrewObject, screw_twist
from trrg_bt.testing import run_yaml
from trrg_bt.tree.params import ParamValueError


def frame(centroid_mm=(0.0, 0.0), axis=(1.0, 0.0), finger="A") -> TactileFrame:
    return TactileFrame(
        finger=finger,
        capture_time_s=0.0,
        sequence=0,
        contact=True,
        contact_centroid_mm=centroid_mm,
        contact_axes=np.array([axis, (-axis[1], axis[0])], float),
    )


# --- the felt contact in frame O ------------------------------------------------------
def test_a_contact_around_the_roller_is_along_the_fingers_at_pivot_0():
    """The patch's y runs against a positive roller's surface motion: +z for A, -z for B
    (the simulator's pen, pushed 3 mm along +z, reads +2.7 mm on A and -2.3 mm on B)."""
    assert contact_offset_m("A", frame((0.0, 2.0)), 0.0, "both") == pytest.approx([0.0, 0.002])
    assert contact_offset_m("B", frame((0.0, 2.0)), 0.0, "both") == pytest.approx([0.0, -0.002])


def test_a_contact_along_the_roller_follows_its_axis_as_it_pivots():
    assert contact_offset_m("A", frame((3.0, 0.0)), 0.0, "both") == pytest.approx([-0.003, 0.0])
    quarter = math.pi / 2
    assert contact_offset_m("A", frame((3.0, 0.0)), quarter, "both") == pytest.approx([0.0, -0.003])
    assert contact_offset_m("B", frame((3.0, 0.0)), quarter, "both") == pytest.approx([0.0, 0.003])


def test_centre_choice_drops_the_other_offset():
    felt = frame((3.0, 2.0))
    assert contact_offset_m("A", felt, 0.0, "around") == pytest.approx([0.0, 0.002])
    assert contact_offset_m("A", felt, 0.0, "along") == pytest.approx([-0.003, 0.0])


def test_the_felt_long_axis_of_a_tilted_pen():
    """A contact whose principal axis runs up the image at 30 deg from the roller's axis."""
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    tilted = frame(axis=(c, -s))  # image rows run down: -s is up the patch
    angle = felt_axis_angle_rad("A", tilted, 0.0)
    assert abs(math.degrees(angle)) == pytest.approx(30.0, abs=1e-6)
    assert felt_axis_angle_rad("A", frame(), 0.0) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("on_pressed_gel", [False, True])
def test_the_rollers_roll_on_the_pressed_gel_only_when_asked(on_pressed_gel):
    """The felt indentation always adds to the half-width; with rolling_on_pressed_gel it
    also comes off the rolling radius, so the rollers turn R / (R - depth) faster."""
    node = HoldContactCentred(
        name="spin",
        params={"rotation_rad_s": (0.0, 6.0, 0.0), "rolling_on_pressed_gel": on_pressed_gel},
    )
    node.indentation_m = 0.0004
    state = HandState(0.0, {f: FingerState(grip_position_m=0.005) for f in ("A", "B")})
    contacts = node.contacts(state)
    assert [c.d_m for c in contacts.values()] == pytest.approx([0.0054, 0.0054])
    depth_m = 0.0004 if on_pressed_gel else 0.0
    assert [c.indentation_m for c in contacts.values()] == [depth_m, depth_m]


@pytest.mark.parametrize(
    ("compensation", "power", "factor"),
    [(False, 2.0, 1.0), (True, 1.0, 1 / math.cos(0.5)), (True, 2.0, 1 / math.cos(0.5) ** 2)],
)
def test_a_swung_pen_is_rolled_faster_by_the_cosine_to_the_power_asked(compensation, power, factor):
    """Swung 0.5 rad off the rollers' axes, the commanded spin about y is divided by
    cos(0.5)^power with swing_compensation, left alone without it; beyond 60 deg the
    factor stops growing."""
    node = HoldContactCentred(
        name="spin",
        params={
            "rotation_rad_s": (0.0, 6.0, 0.0),
            "swing_compensation": compensation,
            "swing_cosine_exponent": power,
        },
    )
    node.centring, node.rate_scale = PICentringLoop(0.0, 0.0, 0.01), 1.0
    node.compensated_swing_rad = 0.5
    assert node.object_twist(None).angular_rad_s[1] == pytest.approx(6.0 * factor)
    node.compensated_swing_rad = 1.4
    capped = 0.5 ** (-power) if compensation else 1.0
    assert node.object_twist(None).angular_rad_s[1] == pytest.approx(6.0 * capped)


def test_one_misread_frame_does_not_move_the_swing_compensated():
    """Felt swings of 0.3 rad every 10 ms, then 3 ticks of one frame read 1.1 rad off: the
    median over 0.2 s stays at 0.3, and over 0 s it is the last swing felt."""
    node = HoldContactCentred(name="spin", params={"rotation_rad_s": (0.0, 6.0, 0.0)})
    node.recent_swings = deque()
    felt = [0.3] * 20 + [1.1] * 3 + [0.3] * 2
    compensated = []
    for tick, swing in enumerate(felt):
        node.swing_rad = swing
        compensated.append(node.median_swing_rad(tick * 0.01))
    assert compensated == pytest.approx([0.3] * len(felt))
    assert len(node.recent_swings) == 21  # the samples of the last 0.2 s
    node.params = HoldContactCentred.Params(rotation_rad_s=(0.0, 6.0, 0.0), swing_median_s=0.0)
    node.swing_rad = 1.1
    assert node.median_swing_rad(len(felt) * 0.01) == pytest.approx(1.1)


def test_translation_along_the_grasp_axis_is_refused_with_the_way_to_do_it():
    with pytest.raises(ParamValueError, match="move_linear"):
        SetObjectTwist.Params(translation_m_s=(0.01, 0.0, 0.0))
    assert HoldContactCentred.Params(rotation_rad_s=(0.0, 2.0, 0.0)).centre == "both"


# --- on the simulator -------------------------------------------------------------------
SPIN = """
    version: 1
    main: t
    trees:
      t:
        sequence:
          children:
            - grasp: {force_n: 5.0, timeout_s: 2.0}
            - move_linear: {offset_m: [0.0, 0.0, 0.02], speed_m_s: 0.05, timeout_s: 3.0}
            - NODE: {rotation_rad_s: [0.0, 6.0, 0.0], duration_s: 4.0EXTRA}
"""


class PenWatch:
    """Run observer: the pen's spin about its own axis and its height, from ground truth."""

    def __init__(self):
        self.turn_rad, self.turning_s = 0.0, 0.0
        self.previous = None
        self.heights_m = []

    def on_start(self, run):
        pass

    def on_tick(self, run):
        truth = run.backend.ground_truth()
        pen = truth.objects["pen"]
        if self.previous is not None and run.tree.root.children[-1].status == Status.RUNNING:
            local = rotation_vector(self.previous.T @ pen.rotation)
            self.turn_rad += abs(local[2])
            self.turning_s += 0.01
            self.heights_m.append(pen.position_m[2])
        self.previous = pen.rotation

    def on_end(self, run, result):
        pass

    @property
    def rate_rad_s(self) -> float:
        return self.turn_rad / self.turning_s


def spin_pen(node: str, extra: str = "", seed: int = 0):
    backend = make_sim("pen", seed, ideal_hand=True, undisturbed=True)  # the rates' bounds
    watch = PenWatch()
    text = SPIN.replace("NODE", node).replace("EXTRA", extra)
    result, board = run_yaml(text, backend, observers=[watch])
    return result, watch, board


@pytest.mark.slow
def test_set_object_twist_spins_the_pen_near_the_commanded_rate(sim_calibrated):
    """Open loop, the half-width is the base joints' alone: the gel's indentation
    (about 0.3 mm of a 4-6 mm radius) makes the pen a few per cent slow."""
    result, watch, _ = spin_pen("set_object_twist")
    assert result.outcome == "success", result.message
    assert 0.85 * 6.0 < watch.rate_rad_s < 1.0 * 6.0


@pytest.mark.slow
def test_hold_contact_centred_spins_at_the_rate_and_keeps_the_pen_up(sim_calibrated):
    """With touch the indentation is added to the half-width, and the contact stays centred."""
    result, watch, board = spin_pen("hold_contact_centred", ", centre: around")
    assert result.outcome == "success", result.message
    assert watch.rate_rad_s == pytest.approx(6.0, rel=0.06)
    heights = np.array(watch.heights_m)
    assert heights.max() - heights.min() < 0.002
    assert board.get("/object/axis_rad") is not None


@pytest.mark.slow
def test_hold_contact_centred_fails_when_nothing_is_felt(sim_calibrated):
    backend = make_sim("empty", 0)
    text = """
        version: 1
        main: t
        trees:
          t:
            hold_contact_centred: {rotation_rad_s: [0.0, 2.0, 0.0], lost_after_s: 0.3}
    """
    result, _ = run_yaml(text, backend)
    assert result.outcome == "failure"
    assert "lost the object" in result.message


# --- screw_object ----------------------------------------------------------------------
def test_a_screw_twist_advances_by_the_pitch_per_radian_and_slides_at_infinite_pitch():
    twist = screw_twist(0.004, 0.008)
    assert twist.linear_m_s == pytest.approx((0.0, 0.004, 0.0))
    assert twist.angular_rad_s == pytest.approx((0.0, 0.5, 0.0))
    slide = screw_twist(0.004, math.inf)
    assert slide.angular_rad_s == (0.0, 0.0, 0.0) and slide.linear_m_s[1] == 0.004


def test_the_pitch_sets_the_cross_angle_from_zero_to_ninety_degrees():
    """Crossed rollers screw with pitch d tan(pivot): a pitch equal to the half-width wants
    45 deg, a pure slide 90 deg (both pivots at the same HAL angle)."""
    d_m = 0.025
    contacts = {f: FingerContact(d_m) for f in ("A", "B")}
    here = {"A": 0.0, "B": 0.0}
    for pitch, degrees in ((d_m, 45.0), (d_m * math.tan(math.radians(10)), 10.0)):
        targets = finger_commands(screw_twist(0.004, pitch), contacts, here)
        assert [math.degrees(t.pivot_rad) for t in targets.values()] == pytest.approx([degrees] * 2)
    slide = finger_commands(screw_twist(0.004, math.inf), contacts, here)
    assert [abs(math.degrees(t.pivot_rad)) for t in slide.values()] == pytest.approx([90.0] * 2)


@pytest.mark.parametrize(
    "params, message",
    [
        ({"waypoints_m": (), "pitch_m_per_rad": 0.01}, "waypoints_m"),
        ({"waypoints_m": (0.01,), "pitch_m_per_rad": 0.0}, "set_object_twist"),
    ],
)
def test_screw_object_refuses_paths_it_cannot_follow(params, message):
    with pytest.raises(ParamValueError, match=message):
        ScrewObject.Params(**params)
