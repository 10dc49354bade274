"""The imperfect simulated hand: each seed draws a build's errors and the pen and planar
scenes draw pokes, deterministically and within their stated ranges; the HAL reads the
hand as its sensors would; `--ideal-hand` and `--no-pokes` give the nominal scene."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trrg_bt.drivers.sim import build_errors, scenes
from trrg_bt.drivers.sim.config import HandParams
from trrg_bt.drivers.sim.harness import make_sim, scene_config
from trrg_bt.errors import UsageError
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hand_model.limits import FINGERS

TASK_SCENES = (
    "empty",
    "pen",
    "card_deck",
    "sphere",
    "prism",
    "planar_ellipse",
    "cable",
    "planar_irregular_a",
    "planar_irregular_b",
    "credit_card",
    "cup_turntable",
)
CALIBRATION_SCENES = ("calib_checkerboard", "calib_slow_roll", "calib_ball_press")
POKED_SCENES = {
    "pen": "pen",
    "planar_ellipse": "ellipse",
    "planar_irregular_a": "irregular_a",
    "planar_irregular_b": "irregular_b",
}


def _inside(values, bounds) -> bool:
    return all(bounds[0] <= v <= bounds[1] for v in values)


@pytest.mark.parametrize("scene", TASK_SCENES)
def test_every_task_scene_draws_a_build_within_its_ranges(scene):
    hands = [scene_config(scene, seed).hand for seed in range(12)]
    for hand in hands:
        assert _inside(hand.pivot_zero_error_rad, build_errors.PIVOT_ZERO_ERROR_RANGE_RAD)
        assert _inside(hand.roller_radius_error_m, build_errors.ROLLER_RADIUS_ERROR_RANGE_M)
        assert _inside(hand.roller_motion_scale, build_errors.ROLLER_MOTION_SCALE_RANGE)
        # the zeros hold the gels' errors and a mid-plane offset, opposite in A and B
        off_m = [
            z - r for z, r in zip(hand.grip_zero_error_m, hand.roller_radius_error_m, strict=True)
        ]
        midplane_m = (off_m[0] - off_m[1]) / 2
        touch_limit_m = build_errors.GRIP_TOUCH_REPEAT_RANGE_M[1]
        assert abs(midplane_m) <= build_errors.GRIP_MIDPLANE_ERROR_RANGE_M[1] + touch_limit_m
        assert abs(off_m[0] + off_m[1]) <= 2 * touch_limit_m  # the gap between the gels
        assert _inside([hand.backlash_rad], build_errors.BACKLASH_RANGE_RAD)
    assert len({hand.build_record()["pivot_zero_error_deg"][0] for hand in hands}) == 12
    for hand in hands:  # each finger its own draw
        assert hand.roller_motion_scale[0] != hand.roller_motion_scale[1]


@pytest.mark.parametrize("scene", ("pen", "card_deck", "cable"))
def test_the_same_seed_gives_the_same_hand_and_pokes(scene):
    first, again = scene_config(scene, 7), scene_config(scene, 7)
    assert first == again
    assert first.hand != scene_config(scene, 8).hand


@pytest.mark.parametrize("scene", ("pen", "card_deck", "planar_irregular_b", "cable"))
def test_drawing_the_hand_leaves_the_seeds_objects_as_on_the_nominal_hand(scene, monkeypatch):
    imperfect = scene_config(scene, 3)
    monkeypatch.setattr(scenes, "drawn_build", lambda rng, hand: hand)
    nominal = scene_config(scene, 3)
    assert nominal.hand == nominal.hand.nominal()
    assert imperfect.objects == nominal.objects
    assert imperfect.tcp_pose == nominal.tcp_pose
    assert imperfect.grip_start_m == nominal.grip_start_m
    assert imperfect.cameras == nominal.cameras
    assert imperfect.pokes == nominal.pokes  # their own stream, too
    assert imperfect.ideal_hand() == nominal


@pytest.mark.parametrize("scene", CALIBRATION_SCENES)
def test_calibration_scenes_keep_the_nominal_hand(scene):
    hand = scene_config(scene, 5).hand
    assert hand == hand.nominal()
    assert hand.backlash_rad == HandParams().backlash_rad


def test_the_ideal_hand_is_the_nominal_one_with_the_seeds_frictions():
    config = scene_config("pen", 2)
    ideal = config.ideal_hand()
    assert ideal.hand.pivot_zero_error_rad == (0.0, 0.0)
    assert ideal.hand.roller_motion_scale == (1.0, 1.0)
    assert ideal.hand.backlash_rad == HandParams().backlash_rad
    assert ideal.hand.roller_friction == config.hand.roller_friction  # a scene draw, kept
    assert ideal.pokes == config.pokes
    assert scene_config("pen", 2, ideal_hand=True) == ideal


@pytest.mark.parametrize("scene", sorted(POKED_SCENES))
def test_pen_and_planar_scenes_poke_their_object(scene):
    for seed in range(6):
        config = scene_config(scene, seed)
        assert len(config.pokes) == build_errors.POKES_PER_RUN
        for poke in config.pokes:
            assert poke.body == POKED_SCENES[scene]
            assert _inside([poke.start_s], build_errors.POKE_START_RANGE_S)
            assert _inside([poke.duration_s], build_errors.POKE_DURATION_RANGE_S)
            assert _inside([math.hypot(*poke.force_n)], build_errors.POKE_FORCE_RANGE_N)
        assert [p.start_s for p in config.pokes] == sorted(p.start_s for p in config.pokes)
        assert config.undisturbed().pokes == ()
        assert scene_config(scene, seed, undisturbed=True).pokes == ()


@pytest.mark.parametrize("scene", ("card_deck", "sphere", "cable", "empty"))
def test_other_scenes_are_not_poked(scene):
    assert scene_config(scene, 1).pokes == ()


def test_bad_build_errors_are_refused():
    with pytest.raises(ValueError, match="roller_motion_scale"):
        HandParams(roller_motion_scale=(1.5, 1.0))
    with pytest.raises(ValueError, match="grip_zero_error_m"):
        HandParams(grip_zero_error_m=(0.0,))
    with pytest.raises(ValueError, match="roller_radius_error_m"):
        HandParams(roller_radius_error_m=(0.003, 0.0))


def _hand_with(**errors) -> HandParams:
    return dataclasses.replace(HandParams(), **errors)


def test_the_base_joint_reads_its_zero_error_off_the_true_position():
    errors_m = (0.0003, -0.0002)
    backend = make_sim("empty", 0, ideal_hand=True, hand=_hand_with(grip_zero_error_m=errors_m))
    hand = backend.devices.hand
    hand.read()
    for name in FINGERS:
        hand.finger(name).command_grip(0.03, 5.0)
    tick(backend, 1.0)
    state = hand.read_state()
    for name, error_m in zip(FINGERS, errors_m, strict=True):
        true_m = float(backend.data.qpos[backend.scene.fingers[name].grip_qpos])
        assert state.fingers[name].grip_position_m == pytest.approx(0.03, abs=2e-5)
        assert true_m - state.fingers[name].grip_position_m == pytest.approx(error_m, abs=1e-12)


def test_a_roller_turns_its_motion_scale_per_radian_its_encoder_reports():
    scales = (1.012, 0.99)
    backend = make_sim("empty", 0, ideal_hand=True, hand=_hand_with(roller_motion_scale=scales))
    hand = backend.devices.hand
    hand.read()
    for name in FINGERS:
        hand.finger(name).command_roller_velocity(2.0)
    tick(backend, 1.0)
    truth = backend.ground_truth()
    for name, scale in zip(FINGERS, scales, strict=True):
        finger = truth.fingers[name]
        assert finger.motor_angle_rad == pytest.approx(2.0, rel=0.01)  # what was asked
        assert finger.gearbox_angle_rad / finger.motor_angle_rad == pytest.approx(scale, abs=1e-9)
        assert abs(finger.backlash_rad) <= backend.config.hand.backlash_rad / 2 + 1e-6


def test_each_roller_is_built_with_its_own_gel_thickness():
    errors_m = (0.00012, -0.0001)
    backend = make_sim("empty", 0, ideal_hand=True, hand=_hand_with(roller_radius_error_m=errors_m))
    model = backend.model
    for name, error_m in zip(FINGERS, errors_m, strict=True):
        mesh = model.geom_dataid[backend.scene.fingers[name].roller_geom]
        first, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = np.asarray(model.mesh_vert[first : first + count])
        radius_m = float(np.hypot(vertices[:, 0], vertices[:, 1]).max())
        assert radius_m == pytest.approx(HandParams().roller_radius_m + error_m, abs=2e-6)


def test_the_nominal_hand_shares_one_roller_mesh():
    backend = make_sim("pen", 0, ideal_hand=True)
    meshes = {backend.model.geom_dataid[ids.roller_geom] for ids in backend.scene.fingers.values()}
    assert len(meshes) == 1


def test_launch_builds_the_drawn_hand_unless_asked_and_records_the_build():
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import hand_build, make_backend
    from trrg_bt.tools.trials.results import format_hand_build

    plugins = load_plugins()
    drawn = make_backend(plugins, "sim", "pen", 4, 100.0)
    ideal = make_backend(plugins, "sim", "pen", 4, 100.0, ideal_hand=True, undisturbed=True)
    assert drawn.config.hand != drawn.config.hand.nominal()
    assert ideal.config.hand == ideal.config.hand.nominal() and ideal.config.pokes == ()
    build = hand_build(drawn)
    assert build["roller_motion_scale"] == [
        round(s, 5) for s in drawn.config.hand.roller_motion_scale
    ]
    assert len(build["pokes"]) == build_errors.POKES_PER_RUN
    line = format_hand_build(build)
    assert line.startswith("hand A/B: pivot zero ") and line.endswith("; 2 pokes")
    assert len(line) < 160
    assert hand_build(make_backend(plugins, "mock", "pen", 4, 100.0)) is None
    with pytest.raises(UsageError, match="--ideal-hand is for a simulated hand"):
        make_backend(plugins, "hardware", None, 0, 100.0, ideal_hand=True)
    with pytest.raises(UsageError, match="--hand-errors is for a simulated hand"):
        make_backend(plugins, "hardware", None, 0, 100.0, hand_errors=("backlash",))
    for backend in (drawn, ideal):
        backend.close()


WAIT_TREE = """version: 1
main: pause
scene: pen
trees:
  pause:
    wait: {duration_s: 0.05}
"""


def test_trrg_run_prints_the_hand_it_built_under_its_header(capsys, tmp_path):
    from trrg_bt.tools import cli

    tree = tmp_path / "pause.yaml"
    tree.write_text(WAIT_TREE)
    assert cli.run_main([str(tree), "--seed", "4", "--quiet"]) == 0
    drawn = capsys.readouterr().out.splitlines()
    assert drawn[1].startswith("hand A/B: pivot zero ") and drawn[1].endswith("; 2 pokes")
    assert cli.run_main([str(tree), "--seed", "4", "--quiet", "--ideal-hand"]) == 0
    ideal = capsys.readouterr().out.splitlines()[1]
    assert ideal == (
        "hand A/B: pivot zero +0.00/+0.00 deg, roller radius +0.000/+0.000 mm, roller motion"
        " +0.00/+0.00 %, base zero +0.000/+0.000 mm, backlash 0.50 deg; 0 pokes"
    )


def test_a_trial_records_the_hand_and_its_pokes(tmp_path):
    from dataclasses import asdict

    from trrg_bt.runtime.launch import LaunchOptions
    from trrg_bt.tools.trials.runs import TrialJob, run_trial

    tree = tmp_path / "pause.yaml"  # the pen scorer reads the spin it is to judge
    tree.write_text(
        WAIT_TREE.replace(
            "trees:", "blackboard:\n  spin_rad_s: [0.0, 6.0, 0.0]\n  spin_duration_s: 1.0\ntrees:"
        )
    )
    trial = run_trial(TrialJob(LaunchOptions(tree=tree, seed=6), "pen_rotate"))
    assert trial.hand == scene_config("pen", 6).build_record()
    assert asdict(trial)["hand"]["pokes"][0]["body"] == "pen"  # as --json writes it
    nominal = LaunchOptions(tree=tree, seed=6, ideal_hand=True, undisturbed=True)
    ideal = run_trial(TrialJob(nominal, "pen_rotate"))
    assert ideal.hand == scene_config("pen", 6, ideal_hand=True, undisturbed=True).build_record()


def test_a_run_may_keep_only_some_of_its_builds_errors(capsys, tmp_path):
    """`--hand-errors`: the seed's drawn errors by name, the others nominal, its pokes kept."""
    from trrg_bt.drivers.sim.config import BUILD_ERRORS
    from trrg_bt.tools import cli

    config = scene_config("pen", 4)
    drawn, nominal = config.hand, config.hand.nominal()
    kept = config.keeping_errors(["backlash", "grip_zero"])
    assert kept.hand.backlash_rad == drawn.backlash_rad != nominal.backlash_rad
    assert kept.hand.grip_zero_error_m == drawn.grip_zero_error_m
    assert kept.hand.pivot_zero_error_rad == nominal.pivot_zero_error_rad
    assert kept.pokes == config.pokes
    assert config.keeping_errors(BUILD_ERRORS).hand == drawn
    assert config.keeping_errors(()).hand == nominal
    tree = tmp_path / "pause.yaml"
    tree.write_text(WAIT_TREE)
    args = [str(tree), "--seed", "4", "--quiet", "--no-pokes"]
    assert cli.run_main([*args, "--hand-errors", "backlash"]) == 0
    header = capsys.readouterr().out.splitlines()[1]
    backlash = math.degrees(drawn.backlash_rad)
    assert header == (
        "hand A/B: pivot zero +0.00/+0.00 deg, roller radius +0.000/+0.000 mm, roller motion"
        f" +0.00/+0.00 %, base zero +0.000/+0.000 mm, backlash {backlash:.2f} deg; 0 pokes"
    )
    assert cli.run_main([str(tree), "--seed", "4", "--quiet", "--hand-errors", "none"]) == 0
    assert capsys.readouterr().out.splitlines()[1].endswith("backlash 0.50 deg; 2 pokes")
    assert cli.run_main([*args, "--hand-errors", "pivot"]) == 2
    err = capsys.readouterr().err
    assert "--hand-errors: unknown build error 'pivot' (did you mean 'pivot_zero'?)" in err
    assert "Traceback" not in err
    assert cli.run_main([str(tree), "--quiet", "--ideal-hand", "--hand-errors", "backlash"]) == 2
    assert "--ideal-hand has none" in capsys.readouterr().err


@pytest.mark.parametrize("zero_error_m", [0.0, 0.0005])
def test_a_grasp_squeezes_a_thin_card_at_its_force_whatever_a_fingers_zero(zero_error_m):
    """Finger B reads its mid-plane half a millimetre out: aimed at the mid-plane, it would
    stop there, short of the 0.76 mm card; the grasp aims past it, so both fingers press
    with the force asked for."""
    from trrg_bt.plugins.grip import Grasp
    from trrg_bt.testing import run_behaviour

    hand = _hand_with(grip_zero_error_m=(0.0, zero_error_m))
    backend = make_sim("credit_card", 0, ideal_hand=True, hand=hand)
    try:
        result, _ = run_behaviour(Grasp("grasp", params={"force_n": 4.0}), backend)
        assert result.outcome == "success", result.message
        tick(backend, 0.5)  # the grip stays latched: let the impact die down
        truth = backend.ground_truth()
        for name in FINGERS:
            pressing_n = sum(
                c.normal_force_n for c in truth.contacts_between("credit_card*", f"{name}_roller")
            )
            assert pressing_n > 0.8 * 4.0  # aimed at the mid-plane: under 0.7 N, or none
    finally:
        backend.close()
