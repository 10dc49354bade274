"""The sim backend behind the HAL: registration, scenes, the runner, safe stop, faults, cameras."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from py_trees.common import Status

from trrg_bt.drivers.sim import SimBackend, SimSceneConfig
from trrg_bt.drivers.sim import scenes as sim_scenes
from trrg_bt.drivers.sim.config import CameraTiming, Poke
from trrg_bt.drivers.sim.harness import make_sim, scene_config
from trrg_bt.drivers.sim.tactile.capture import SimCamera, SimView
from trrg_bt.errors import DriverFault
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.backend import BackendOptions
from trrg_bt.hal.camera import CameraFrame
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_angle
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.testing import make_backend, run_behaviour, run_yaml
from trrg_bt.tree.node import Action

ALL_SCENES = ("empty", "pen", "card_deck", "sphere", "prism", "planar_ellipse", "cable")


@pytest.fixture
def sim_plugins():
    """Every installed plugin: the simulator's is one of them."""
    plugins = load_plugins()
    assert "sim" in plugins.backends
    return plugins


# --- registration and set-up -------------------------------------------------------------
def test_plugin_registers_the_backend_and_adds_sim_builders_to_shared_scenes(sim_plugins):
    assert sim_plugins.backends["sim"] is SimBackend
    for name in ALL_SCENES:
        assert "sim" in sim_plugins.scenes[name].builders
    for name in ("empty", "pen", "card_deck"):  # the mock's scenes gain a sim set-up
        assert set(sim_plugins.scenes[name].builders) == {"mock", "sim"}
    assert SimBackend.realtime is False and SimBackend.tactile_sensor == "tactile"


def test_make_backend_builds_a_started_sim_from_a_scene_and_seed(sim_plugins):
    backend = make_backend(sim_plugins, "card_deck", seed=5, backend="sim")
    assert isinstance(backend, SimBackend) and backend.started
    # a run's default: the scene on the hand its seed draws, with its pokes
    assert backend.config == scene_config("card_deck", 5)
    assert backend.config.hand != backend.config.hand.nominal()
    assert backend.devices.cameras == {}


def test_no_scene_config_means_the_empty_scene_and_a_wrong_config_is_refused():
    backend = SimBackend(BackendOptions())
    assert backend.ground_truth().scene == "empty" and backend.ground_truth().objects == {}
    with pytest.raises(TypeError, match="SimSceneConfig"):
        SimBackend(BackendOptions(scene_config={"pen": 1}))


def test_config_errors_say_what_is_wrong():
    with pytest.raises(ValueError, match="finger A grip_start_m"):
        SimSceneConfig(grip_start_m=(0.2, 0.0))
    cable = scene_config("cable", 0)
    with pytest.raises(ValueError, match="discrete"):
        dataclasses.replace(cable, contact=dataclasses.replace(cable.contact, integrator="Euler"))
    with pytest.raises(ValueError, match="integrator"):
        dataclasses.replace(cable.contact, integrator="leapfrog")


def test_ground_truth_is_not_reachable_from_devices():
    devices = make_sim("pen").devices
    reachable = [devices.clock, devices.hand, devices.arm, *devices.cameras.values()]
    assert not any(hasattr(thing, "ground_truth") for thing in reachable)


@pytest.mark.parametrize(
    "scene, field, bounds",
    [
        ("pen", "radius_m", sim_scenes.PEN_RADIUS_RANGE_M),
        ("pen", "mass_kg", sim_scenes.PEN_MASS_RANGE_KG),
        ("sphere", "radius_m", sim_scenes.SPHERE_RADIUS_RANGE_M),
        ("card_deck", "n_cards", sim_scenes.DECK_CARDS_RANGE),
        ("card_deck", "card_mass_kg", sim_scenes.CARD_MASS_RANGE_KG),
    ],
)
def test_scenes_randomise_within_their_stated_ranges(scene, field, bounds):
    values = [getattr(scene_config(scene, seed).objects[0], field) for seed in range(20)]
    assert all(bounds[0] <= v <= bounds[1] for v in values)
    assert len(set(values)) > 1
    frictions = [scene_config(scene, seed).hand.roller_friction for seed in range(20)]
    low, high = sim_scenes.ROLLER_FRICTION_RANGE
    assert all(low <= f <= high for f in frictions)


def test_cards_slide_on_each_other_more_easily_than_under_the_roller():
    for seed in range(10):
        config = scene_config("card_deck", seed)
        deck = config.objects[0]
        assert max(deck.card_frictions) < config.hand.roller_friction


@pytest.mark.parametrize("scene", ALL_SCENES)
def test_every_scene_builds_the_same_for_a_seed_and_starts_at_rest(scene):
    assert scene_config(scene, 7) == scene_config(scene, 7)
    assert scene_config(scene, 7) != scene_config(scene, 8)
    backend = make_sim(scene, 7)
    before = backend.ground_truth()
    tick(backend, 0.2)
    after = backend.ground_truth()
    tolerance_m = 0.005 if scene == "cable" else 1e-4  # a cable's free end droops a little
    for name, body in before.objects.items():
        moved_m = np.linalg.norm(np.subtract(after.objects[name].position_m, body.position_m))
        assert moved_m < tolerance_m, f"{scene}: {name} moved {moved_m * 1000:.2f} mm at rest"
    assert after.faults == ()


def test_negative_time_steps_are_refused():
    with pytest.raises(ValueError, match="backwards"):
        make_sim("empty").step(-0.01)


# --- command log ---------------------------------------------------------------------------
# --- the runner and the safe stop -------------------------------------------------------------
class LiftAndSpinPen(Action):
    """Grips the pen, lifts it 2 cm, then spins it for ever: only a timeout ends the run."""

    type_name = "test_lift_and_spin_pen"

    def initialise(self) -> None:
        self.lifted = False

    def update(self) -> Status:
        ctx = self.ctx
        now_s = ctx.clock.now_s()
        for finger in FINGERS:
            ctx.hand.finger(finger).command_grip(0.0, 5.0)
        if now_s >= 0.4 and not self.lifted:
            pose = ctx.arm.read().tcp_pose
            x, y, z = pose.position_m
            ctx.arm.move_linear(Pose((x, y, z + 0.02), pose.rotation_rad), 0.05, 0.5)
            self.lifted = True
        if now_s >= 0.8:  # spin while the arm is still rising: the stop must halt both
            for finger in FINGERS:
                ctx.hand.finger(finger).command_roller_velocity(3.0)
        return Status.RUNNING


def test_safe_stop_stops_rollers_and_arm_and_the_grip_holds(sim_plugins):
    backend = make_sim("pen", 0)
    result, _ = run_behaviour(LiftAndSpinPen("spin"), backend, timeout_s=1.0, plugins=sim_plugins)
    assert result.outcome == "timeout" and result.exit_code == 3
    assert result.safe_stop_problems == []
    last = backend.hand_commands()[-1]
    for name, command in last.fingers.items():
        state = backend.devices.hand.state.fingers[name]
        assert command.roller_velocity_rad_s == 0.0 and command.roller_angle_rad is None
        assert command.grip_position_m == state.grip_position_m
        assert command.grip_force_limit_n == 5.0
    assert backend.command_log[-1].device == "arm" and backend.command_log[-1].call == "stop"
    spinning = backend.ground_truth()
    assert spinning.fingers["A"].motor_angle_rad > 0.3  # it was rolling when stopped
    tick(backend, 0.2)  # after the run the world goes on: the stop settles
    settled = backend.ground_truth()
    tick(backend, 0.5)
    held = backend.ground_truth()
    for finger in FINGERS:
        before, after = settled.fingers[finger], held.fingers[finger]
        assert abs(after.motor_angle_rad - before.motor_angle_rad) < 1e-3  # rollers stopped
        assert abs(after.roller_angle_rad - before.roller_angle_rad) < 1e-2
        assert after.contact_normal_force_n > 0.8 * 5.0  # the grip holds at its position
    assert not backend.devices.arm.read().moving
    assert held.tcp_pose == settled.tcp_pose
    pen_before, pen_after = settled.objects["pen"], held.objects["pen"]
    assert pen_after.position_m == pytest.approx(pen_before.position_m, abs=1e-4)
    assert pen_after.position_m[2] > spinning.objects["pen"].position_m[2] - 0.001  # held up
    assert rotation_angle(pen_before.rotation.T @ pen_after.rotation) < 0.02  # not turning


def test_the_builtin_grasp_lift_and_roll_nodes_spin_the_pen_on_the_sim(sim_plugins):
    """A YAML tree of the real behaviours, run by the real runner, does what it says."""
    backend = make_sim("pen", 2)
    tree = """
        version: 1
        main: spin_pen
        trees:
          spin_pen:
            sequence:
              children:
                - grasp: {force_n: 5.0, timeout_s: 1.0}
                - move_linear: {offset_m: [0.0, 0.0, 0.02], speed_m_s: 0.05, timeout_s: 2.0}
                - roll: {finger: both, speed_rad_s: 2.0, angle_rad: 1.0}
    """
    result, _ = run_yaml(tree, backend, plugins=sim_plugins, timeout_s=5.0)
    assert result.outcome == "success", result.message
    truth = backend.ground_truth()
    assert truth.objects["pen"].position_m[2] > backend.config.objects[0].center_m[2] + 0.015
    for finger in FINGERS:
        assert truth.fingers[finger].motor_angle_rad >= 1.0  # roll ran to its angle
        assert truth.fingers[finger].contact_normal_force_n > 4.0  # and the pen is held


class PressIntoTheTable(Action):
    """Drives the hand down into the table until the arm protective-stops."""

    type_name = "test_press_into_the_table"

    def initialise(self) -> None:
        pose = self.ctx.arm.read().tcp_pose
        x, y, z = pose.position_m
        self.ctx.arm.move_linear(Pose((x, y, z - 0.25), pose.rotation_rad), 0.1, 1.0)

    def update(self) -> Status:
        return Status.RUNNING


def test_pressing_too_hard_is_a_protective_stop_and_a_fault(sim_plugins):
    backend = make_sim("empty", 0)
    result, _ = run_behaviour(
        PressIntoTheTable("press"), backend, timeout_s=5.0, plugins=sim_plugins
    )
    assert result.outcome == "fault" and result.exit_code == 3
    assert "arm: protective stop" in result.message and "limit 150 N" in result.message
    assert result.sim_time_s < 3.0
    state = backend.devices.arm.read()
    assert state.protective_stop and not state.moving
    arm = backend.devices.arm
    pose = state.tcp_pose
    arm.move_linear(Pose(pose.position_m, pose.rotation_rad), 0.1, 1.0)  # ignored now
    assert not arm.read().moving


def test_diverged_physics_is_a_driver_fault():
    backend = make_sim("pen", 0)
    backend.data.qvel[backend.scene.fingers["A"].grip_dof] = np.nan
    backend.step(0.01)
    with pytest.raises(DriverFault, match="simulator: the physics diverged"):
        backend.check_faults()


# --- how cameras will attach -----------------------------------------------------------------
class RollerAngleCamera(SimCamera):
    """A stand-in tactile camera: its 'image' is the true roller angle at capture."""

    def __init__(self, finger: str, timing: CameraTiming, clock):
        super().__init__(finger, timing)
        self.clock = clock
        self.captured: list[tuple[int, float, float]] = []  # index, time, true angle

    def capture(self, view: SimView, index: int) -> None:
        truth = view.ground_truth()
        assert view.data.time == pytest.approx(self.capture_time_s(index), abs=0.0011)
        self.captured.append((index, view.time_s, truth.fingers[self.finger].roller_angle_rad))

    def latest(self) -> CameraFrame | None:
        ready = [c for c in self.captured if c[1] + self.timing.latency_s <= self.clock.now_s()]
        if not ready:
            return None
        index, time_s, angle_rad = ready[-1]
        return CameraFrame(np.full((1, 1, 3), 0, np.uint8), time_s, index)


def test_cameras_capture_at_their_frame_times_and_deliver_after_their_latency():
    backend = make_sim("pen", 0)
    timing = CameraTiming(frame_rate_hz=30.0, latency_s=0.02, phase_s=0.005)
    camera = RollerAngleCamera("A", timing, backend.clock)
    backend.attach_camera(camera)
    assert backend.devices.cameras == {"A": camera}
    with pytest.raises(ValueError, match="already has a camera"):
        backend.attach_camera(RollerAngleCamera("A", timing, backend.clock))
    backend.devices.hand.read()
    backend.devices.hand.A.command_roller_velocity(2.0)
    tick(backend, 0.3)
    indices = [c[0] for c in camera.captured]
    assert indices == list(range(9))  # 0.005 + k / 30 s up to 0.3 s
    assert [c[1] for c in camera.captured] == pytest.approx([0.005 + k / 30 for k in range(9)])
    frame = camera.latest()
    assert frame is not None and frame.sequence == 8  # captured at 0.272 s, ready at 0.292 s
    angles = [c[2] for c in camera.captured]
    assert all(b > a for a, b in zip(angles[2:], angles[3:], strict=False))  # it rolls


def test_roller_history_refuses_times_it_does_not_hold():
    backend = make_sim("empty", 0)
    tick(backend, 0.1)
    with pytest.raises(ValueError, match="outside the roller history"):
        backend.roller_angles_at("A", 5.0)
    with pytest.raises(ValueError, match="no finger 'C'"):
        backend.roller_angles_at("C", 0.05)


def test_a_poke_pushes_its_body_only_while_it_lasts():
    """A pen resting on its posts, pushed up with more than its weight from 0.2 s to 0.3 s:
    it leaves the posts during the poke and not before."""
    backend = make_sim("pen", 0, pokes=(Poke("pen", 0.2, 0.1, (0.0, 0.0, 1.0)),))
    rest_z = backend.ground_truth().objects["pen"].position_m[2]
    tick(backend, 0.2)
    assert backend.ground_truth().objects["pen"].position_m[2] == pytest.approx(rest_z, abs=2e-4)
    tick(backend, 0.1)
    pen = backend.ground_truth().objects["pen"]
    assert pen.position_m[2] > rest_z + 0.005 and pen.linear_velocity_m_s[2] > 0.05
    tick(backend, 0.01)
    assert not backend.data.xfrc_applied.any()  # over: nothing pushes any more


def test_a_poke_on_a_body_the_scene_lacks_is_refused():
    with pytest.raises(ValueError, match="body 'cup'"):
        make_sim("pen", 0, pokes=(Poke("cup", 0.2, 0.1, (0.0, 0.0, 1.0)),))
