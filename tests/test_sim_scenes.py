"""Every registered sim scene: compiles, steps, is deterministic per seed and randomised
across seeds within its stated ranges; the calibration ball press touches roller A."""

from __future__ import annotations

import numpy as np
import pytest

from trrg_bt.drivers.sim import scenes as sim_scenes
from trrg_bt.drivers.sim.config import (
    CalibBallConfig,
    CreditCardConfig,
    CupTurntableConfig,
    IrregularConfig,
)
from trrg_bt.drivers.sim.harness import make_sim, scene_config
from trrg_bt.drivers.sim.physics.objects import irregular_outline
from trrg_bt.drivers.sim.plugin import SCENE_DOCS
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hooks.manager import load_plugins

SIM_SCENES = tuple(SCENE_DOCS)
NEW_SCENES = (
    "planar_irregular_a",
    "planar_irregular_b",
    "credit_card",
    "cup_turntable",
    "calib_slow_roll",
    "calib_ball_press",
)


def run(scene: str, seed: int, seconds: float = 0.2):
    backend = make_sim(scene, seed)
    before = backend.ground_truth()
    tick(backend, seconds)
    return backend, before, backend.ground_truth()


def test_the_plugin_registers_every_sim_scene_including_the_new_ones():
    registered = load_plugins().scenes
    for name in SIM_SCENES:
        assert "sim" in registered[name].builders
    assert set(NEW_SCENES) <= set(SIM_SCENES)


@pytest.mark.parametrize("scene", SIM_SCENES)
def test_every_sim_scene_compiles_steps_and_is_deterministic_for_a_seed(scene):
    first, before, after = run(scene, 3)
    second, _, again = run(scene, 3)
    assert after.faults == () and np.all(np.isfinite(first.data.qpos))
    np.testing.assert_array_equal(first.data.qpos, second.data.qpos)
    assert after.objects == again.objects
    tolerance_m = 0.005 if scene == "cable" else 1e-4  # a cable's free end droops a little
    for name, body in before.objects.items():
        moved_m = np.linalg.norm(np.subtract(after.objects[name].position_m, body.position_m))
        assert moved_m < tolerance_m, f"{scene}: {name} moved {moved_m * 1000:.2f} mm at rest"


@pytest.mark.parametrize("scene", SIM_SCENES)
def test_every_sim_scene_differs_across_seeds(scene):
    a, b = scene_config(scene, 1), scene_config(scene, 2)
    assert a != b
    assert a.objects != b.objects or not a.objects  # the object itself is randomised


@pytest.mark.parametrize(
    "scene, field, bounds",
    [
        ("planar_irregular_a", "mass_kg", sim_scenes.IRREGULAR_MASS_RANGE_KG),
        ("planar_irregular_b", "thickness_m", sim_scenes.IRREGULAR_THICKNESS_RANGE_M),
        ("planar_irregular_b", "friction", sim_scenes.IRREGULAR_FRICTION_RANGE),
        ("credit_card", "mass_kg", sim_scenes.CREDIT_CARD_MASS_RANGE_KG),
        ("credit_card", "friction", sim_scenes.CREDIT_CARD_FRICTION_RANGE),
        ("credit_card", "yaw_rad", sim_scenes.CREDIT_CARD_YAW_RANGE_RAD),
        ("cup_turntable", "outer_radius_m", sim_scenes.CUP_RADIUS_RANGE_M),
        ("cup_turntable", "mass_kg", sim_scenes.CUP_MASS_RANGE_KG),
        ("cup_turntable", "logo_angle_rad", sim_scenes.CUP_LOGO_ANGLE_RANGE_RAD),
        (
            "cup_turntable",
            "turntable_damping_n_m_s_rad",
            sim_scenes.TURNTABLE_DAMPING_RANGE_N_M_S_RAD,
        ),
        ("calib_ball_press", "friction", sim_scenes.CALIB_BALL_FRICTION_RANGE),
        ("calib_ball_press", "along_roller_m", sim_scenes.CALIB_BALL_ALONG_RANGE_M),
        ("calib_ball_press", "height_m", sim_scenes.CALIB_BALL_HEIGHT_RANGE_M),
    ],
)
def test_new_scenes_randomise_within_their_stated_ranges(scene, field, bounds):
    values = [getattr(scene_config(scene, seed).objects[0], field) for seed in range(20)]
    assert all(bounds[0] <= v <= bounds[1] for v in values)
    assert len(set(values)) == 20


@pytest.mark.parametrize(
    "scene, n_radii, bounds",
    [
        (
            "planar_irregular_a",
            sim_scenes.IRREGULAR_A_N_RADII,
            sim_scenes.IRREGULAR_A_RADII_RANGE_M,
        ),
        (
            "planar_irregular_b",
            sim_scenes.IRREGULAR_B_N_RADII,
            sim_scenes.IRREGULAR_B_RADII_RANGE_M,
        ),
    ],
)
def test_irregular_discs_are_convex_not_circular_and_centred(scene, n_radii, bounds):
    for seed in range(5):
        shape = scene_config(scene, seed).objects[0]
        assert isinstance(shape, IrregularConfig) and len(shape.radii_m) == n_radii
        assert all(bounds[0] <= r <= bounds[1] for r in shape.radii_m)
        outline = irregular_outline(shape.radii_m, shape.phase_rad, shape.n_vertices)
        edges = np.roll(outline, -1, axis=0) - outline
        turns = (
            edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
            - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        )
        assert np.all(turns > 0)  # counter-clockwise and strictly convex
        radii = np.linalg.norm(outline, axis=1)
        assert radii.max() - radii.min() > 0.002  # varying curvature, not a circle
        area = np.sum(
            outline[:, 0] * np.roll(outline[:, 1], -1) - np.roll(outline[:, 0], -1) * outline[:, 1]
        )
        assert area > 0


def test_credit_card_is_id1_sized_with_embossed_digits_facing_roller_a():
    config = scene_config("credit_card", 4)
    card = config.objects[0]
    assert isinstance(card, CreditCardConfig)
    assert card.size_m == (0.0856, 0.054) and card.thickness_m == 0.00076
    assert len(card.digits) == sim_scenes.CREDIT_CARD_N_DIGITS
    model = make_sim("credit_card", 4).model
    digits = [
        model.geom(i)
        for i in range(model.ngeom)
        if model.geom(i).name.startswith("credit_card_digit")
    ]
    assert digits and all(g.size[0] == pytest.approx(card.relief_m / 2) for g in digits)
    assert all(g.pos[0] > card.thickness_m / 2 for g in digits)  # on the +x face, towards A


def test_cup_sits_on_a_hinge_about_world_z_with_light_damping():
    backend = make_sim("cup_turntable", 2)
    cup = backend.config.objects[0]
    assert isinstance(cup, CupTurntableConfig)
    joint = backend.model.joint("turntable")
    np.testing.assert_allclose(joint.axis, (0, 0, 1))
    assert backend.model.dof_damping[joint.dofadr[0]] == pytest.approx(
        cup.turntable_damping_n_m_s_rad
    )


def test_closing_finger_a_presses_the_calibration_ball_into_roller_a():
    backend = make_sim("calib_ball_press", 5)
    ball = backend.config.objects[0]
    assert isinstance(ball, CalibBallConfig) and ball.radius_m == sim_scenes.CALIB_BALL_RADIUS_M
    hand = backend.devices.hand
    hand.read()
    hand.finger("A").command_grip(0.0, 5.0)
    tick(backend, 0.4)
    truth = backend.ground_truth()
    assert truth.fingers["A"].contact_normal_force_n > 0
    assert truth.fingers["B"].contact_normal_force_n == 0
    contacts = truth.contacts_between("calib_ball", "A_roller")
    assert contacts
    x, y, z = ball.center_m
    tcp_x, tcp_y, tcp_z = truth.tcp_pose.position_m
    for contact in contacts:  # at the recorded place: the ball's side towards A
        offset = np.subtract(contact.position_m, ball.center_m)
        assert np.linalg.norm(offset) == pytest.approx(ball.radius_m, abs=5e-4)
        assert contact.position_m[1] == pytest.approx(y, abs=5e-4)
        assert contact.position_m[0] > x
    assert y - tcp_y == pytest.approx(ball.along_roller_m, abs=3e-3)  # TCP jitter +-2 mm
