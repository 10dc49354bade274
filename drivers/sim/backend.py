"""`SimBackend`: the TRRG hand on a UR5e in MuJoCo, advanced only by `step(dt_s)`.

Deterministic: the scene config (built from the seed) fixes the model and the start,
MuJoCo is deterministic, so the same config and commands give the same trajectory.
Ground truth (`ground_truth()`), the command log and the roller history stay on the
backend object, out of reach of behaviours, which only get `devices`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from trrg_bt.drivers.command_log import CommandLog, CommandRecord
from trrg_bt.drivers.sim.arm import SimArm
from trrg_bt.drivers.sim.config import SimSceneConfig
from trrg_bt.drivers.sim.hand import SimHand
from trrg_bt.drivers.sim.physics.drives import HandDrives
from trrg_bt.drivers.sim.physics.history import RollerHistory
from trrg_bt.drivers.sim.physics.model import CompiledScene, compile_scene
from trrg_bt.drivers.sim.physics.truth import (
    FingerTruth,
    SimGroundTruth,
    hand_contact_force_fast_n,
    hand_contact_force_n,
    read_body,
    read_contacts,
    roller_contact_forces,
)
from trrg_bt.drivers.sim.scene_view import MujocoSceneView
from trrg_bt.drivers.sim.tactile.capture import SimCamera, SimView
from trrg_bt.errors import DriverFault
from trrg_bt.hal.backend import Backend, BackendOptions
from trrg_bt.hal.clock import SimClock
from trrg_bt.hal.devices import Devices
from trrg_bt.hal.hand import HandCommand
from trrg_bt.hand_model.limits import FINGERS

_TIME_EPS_S = 1e-9


class SimBackend(Backend):
    """MuJoCo behind the HAL; see drivers/sim/config.py for what shapes a scene."""

    name = "sim"
    doc = (
        "MuJoCo simulation of the TRRG on a kinematic UR5e: rolling contacts, synthetic"
        " tactile camera frames read by the perception pipeline."
    )
    realtime = False
    tactile_sensor = "tactile"  # the perception pipeline, as on the real hand
    self_calibrating = True  # calibration scenes exist: the sensors calibrate once, cached
    default_scene = "empty"

    def __init__(self, options: BackendOptions | None = None):
        options = options if options is not None else BackendOptions()
        super().__init__(options)
        config = options.scene_config if options.scene_config is not None else SimSceneConfig()
        if not isinstance(config, SimSceneConfig):
            raise TypeError(
                "the sim backend needs a SimSceneConfig (built by a scene's 'sim' builder),"
                f" got {type(config).__name__}"
            )
        self.config = config
        self.scene: CompiledScene = compile_scene(config)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.clock = SimClock()
        self.command_log = CommandLog()
        self.drives = HandDrives(
            config.hand, self.scene.fingers, config.grip_start_m, config.pivot_start_rad
        )
        self.arm = SimArm(self.clock, self.command_log, config.tcp_pose)
        self.hand = SimHand(self.scene, self.data, self.drives, self.clock, self.command_log)
        self._devices = Devices(self.clock, self.hand, self.arm)
        self.history = RollerHistory(config.history_s)
        self._cameras: list[SimCamera] = []
        self._next_capture: dict[int, int] = {}  # id(camera) -> next frame index
        self._events: list[str] = []  # faults the simulation caused
        self._scene_view: MujocoSceneView | None = None  # made when a recorder asks
        self.started = False
        self.closed = False
        self._poke_bodies = [_body_id(self.model, poke.body) for poke in config.pokes]
        self._arm_slices = (
            slice(self.scene.arm_qpos, self.scene.arm_qpos + 7),
            slice(self.scene.arm_dof, self.scene.arm_dof + 6),
        )
        self._reset()

    @property
    def devices(self) -> Devices:
        return self._devices

    def start(self) -> None:
        """Nothing to connect; safe to call more than once."""
        self.started = True

    def close(self) -> None:
        self.closed = True

    # --- cameras (tactile/camera.py attaches them) -------------------------------------
    def attach_camera(self, camera: SimCamera) -> None:
        """Add a tactile camera: it appears in `devices.cameras` and is called at captures."""
        if camera.finger not in FINGERS:
            raise ValueError(f"camera for unknown finger '{camera.finger}' (A or B)")
        if camera.finger in self._devices.cameras:
            raise ValueError(f"finger {camera.finger} already has a camera")
        self._cameras.append(camera)
        self._devices.cameras[camera.finger] = camera
        self._next_capture[id(camera)] = camera.next_capture_index(self.clock.now_s() - 1e-12)

    def use_tactile_cameras(self) -> None:
        """Turn the tactile cameras on (once) for a sensor that reads them."""
        if not self._devices.cameras:
            self.enable_tactile_cameras()

    def scene_view(self) -> MujocoSceneView:
        """The scene's solids, poses and contacts as they are now (for a 3-D replay)."""
        if self._scene_view is None:
            self._scene_view = MujocoSceneView(self.scene, self.data)
        return self._scene_view

    def sensor_id(self, finger: str) -> str:
        """A fingerprint of the simulated sensor's optics, print and lights: calibration
        made before they changed does not apply."""
        from trrg_bt.drivers.sim.tactile.camera import sensor_fingerprint

        return sensor_fingerprint()

    def load_cell(self, finger: str, sequence: int) -> tuple[float, tuple[float, float]]:
        """The calibration rig's reference load cell at frame `sequence` of `finger`'s
        camera: the normal force on the roller and the tangential one (along u, along v),
        N. For calibration procedures only (a real rig has an F/T sensor there)."""
        camera = self._devices.cameras.get(finger)
        if camera is None:
            raise ValueError(f"finger {finger} has no tactile camera")
        for capture in reversed(camera.truth):
            if capture.sequence == sequence:
                return capture.normal_force_n, capture.tangential_force_n
        raise ValueError(f"frame {sequence} of camera {finger} is no longer recorded")

    def enable_tactile_cameras(self, **options) -> None:
        """Attach both fingers' simulated tactile cameras (tactile/camera.py; off by
        default: they cost ray casts at 30 Hz per finger and a render per frame read)."""
        from trrg_bt.drivers.sim.tactile.camera import attach_tactile_cameras

        attach_tactile_cameras(self, **options)

    # --- stepping --------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance by `dt_s`: physics steps of `timestep_s`, split at camera captures."""
        if not dt_s >= 0:
            raise ValueError(f"time cannot go backwards (dt_s={dt_s})")
        end_s = self.clock.now_s() + dt_s
        timestep_s = self.model.opt.timestep
        self._apply_pokes(self.clock.now_s())
        while True:
            capture_s, camera = self._next_capture_time()
            segment_end_s = min(end_s, capture_s)
            steps = round((segment_end_s - self.data.time) / timestep_s)
            if steps > 0:
                self._physics_steps(steps, timestep_s)
            if camera is not None and capture_s <= end_s + _TIME_EPS_S:
                self._capture(camera, capture_s)
                continue
            break
        self.clock.advance(end_s - self.clock.now_s())
        self._record_history(self.clock.now_s())
        self._check_physics()

    def _physics_steps(self, steps: int, timestep_s: float) -> None:
        """`steps` MuJoCo steps: the arm and drives write their inputs before each one.

        When the arm stands still and the drives' inputs are steady, the rest of the run
        of steps goes to MuJoCo in one call (the same arithmetic, far less Python).
        """
        model, data = self.model, self.data
        qpos_arm, qvel_arm = self._arm_slices
        done = 0
        while done < steps:
            if self.arm.tcp.moving:
                self.arm.drive(data.qpos[qpos_arm], data.qvel[qvel_arm], timestep_s)
            else:
                self.arm.pin(data.qpos[qpos_arm], data.qvel[qvel_arm])
            self.drives.apply(model, data, timestep_s)
            if not self.arm.tcp.moving and self.drives.steady:
                remaining = steps - done
                mujoco.mj_step(model, data, nstep=remaining)
                self.drives.coast(remaining - 1, timestep_s)
                done = steps
            else:
                mujoco.mj_step(model, data)
                done += 1

    def _apply_pokes(self, time_s: float) -> None:
        """The scene's pushes active at `time_s`, held for this `step` (10 ms at 100 Hz)."""
        if not self._poke_bodies:
            return
        self.data.xfrc_applied[self._poke_bodies, :] = 0.0
        for poke, body_id in zip(self.config.pokes, self._poke_bodies, strict=True):
            if poke.active(time_s):
                self.data.xfrc_applied[body_id, :3] += poke.force_n

    def _next_capture_time(self) -> tuple[float, SimCamera | None]:
        best_s, best = math.inf, None
        for camera in self._cameras:
            capture_s = camera.capture_time_s(self._next_capture[id(camera)])
            if capture_s < best_s:
                best_s, best = capture_s, camera
        return best_s, best

    def _capture(self, camera: SimCamera, capture_s: float) -> None:
        index = self._next_capture[id(camera)]
        self._next_capture[id(camera)] = index + 1
        self._record_history(capture_s)
        view = SimView(self.scene, self.data, capture_s, lambda: self.ground_truth(capture_s))
        camera.capture(view, index)

    def check_faults(self) -> None:
        """Raise `DriverFault` for the first fault the simulation has caused."""
        if self._events:
            raise DriverFault(self._events[0])

    # --- for tests, cameras and scoring (never for behaviours) --------------------------
    def ground_truth(self, time_s: float | None = None) -> SimGroundTruth:
        """The world now (`time_s` only labels it, for captures between ticks)."""
        model, data = self.model, self.data
        contacts = read_contacts(self.scene, data)
        roller_forces = roller_contact_forces(self.scene, contacts)
        fingers = {}
        for name in FINGERS:
            ids = self.scene.fingers[name]
            state = self.hand.finger_state(name)
            normal_n, net = roller_forces[name]
            fingers[name] = FingerTruth(
                grip_position_m=state.grip_position_m,
                grip_actuator_force_n=state.grip_force_n,
                grip_force_limit_n=self.drives.force_limit_n(name),
                gel_compression_m=float(data.qpos[ids.gel_normal_qpos]),
                gel_along_m=float(data.qpos[ids.gel_along_qpos]),
                pivot_rad=float(data.qpos[ids.pivot_qpos]),
                motor_angle_rad=state.roller_angle_rad,
                roller_angle_rad=float(data.qpos[ids.motor_qpos] + data.qpos[ids.backlash_qpos]),
                roller_velocity_rad_s=float(data.qvel[ids.motor_dof] + data.qvel[ids.backlash_dof]),
                contact_normal_force_n=normal_n,
                contact_force_n=tuple(float(v) for v in net),
                gearbox_angle_rad=float(data.qpos[ids.motor_qpos]),
            )
        return SimGroundTruth(
            time_s=self.clock.now_s() if time_s is None else time_s,
            physics_time_s=float(data.time),
            scene=self.config.scene,
            tcp_pose=self.arm.tcp.pose(),
            fingers=fingers,
            objects={name: read_body(model, data, name) for name in self.scene.object_bodies},
            contacts=contacts,
            hand_contact_force_n=hand_contact_force_n(roller_forces),
            protective_stop=self.arm.tcp.protective_stop_active,
            faults=tuple(self._events),
        )

    def roller_angles_at(self, finger: str, time_s: float) -> tuple[float, float]:
        """(true roller angle, motor angle) of `finger` at a past `time_s` (see history.py)."""
        return self.history.angles_at(finger, time_s)

    def hand_commands(self) -> list[HandCommand]:
        return self.command_log.hand_commands()

    def arm_calls(self, call: str | None = None) -> list[CommandRecord]:
        return self.command_log.arm_calls(call)

    # --- internals -------------------------------------------------------------------
    def _reset(self) -> None:
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        for name, grip_m, pivot_rad in zip(
            FINGERS, self.config.grip_start_m, self.config.pivot_start_rad, strict=True
        ):
            ids = self.scene.fingers[name]
            true_pivot_rad = pivot_rad + self.drives.pivot_zero_error_rad(name)
            data.qpos[ids.grip_qpos] = grip_m
            data.qpos[ids.pivot_qpos] = true_pivot_rad
            data.ctrl[ids.grip_actuator] = grip_m
            data.ctrl[ids.pivot_actuator] = true_pivot_rad
        qpos_arm, qvel_arm = self._arm_slices
        self.arm.pin(data.qpos[qpos_arm], data.qvel[qvel_arm])
        mujoco.mj_forward(model, data)
        self._record_history(0.0)

    def _record_history(self, time_s: float) -> None:
        data = self.data
        angles = {}
        for name in FINGERS:
            ids = self.scene.fingers[name]
            gearbox = float(data.qpos[ids.motor_qpos])
            read = gearbox / self.drives.roller_motion_scale(name)  # what the encoder says
            angles[name] = (gearbox + float(data.qpos[ids.backlash_qpos]), read)
        self.history.record(time_s, angles)

    def _check_physics(self) -> None:
        """Divergence and the UR controller's protective stop, once per `step` call."""
        data = self.data
        now_s = self.clock.now_s()
        bad_qacc = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        if bad_qacc or not np.all(np.isfinite(data.qpos)):
            if not any(e.startswith("simulator:") for e in self._events):
                self._events.append(
                    f"simulator: the physics diverged at t={now_s:.3f} s in scene"
                    f" '{self.config.scene}' (MuJoCo: bad accelerations); the run cannot go on"
                )
            return
        if self.arm.tcp.protective_stop_active:
            return
        force_n = hand_contact_force_fast_n(self.scene, data)
        limit_n = self.config.protective_stop_force_n
        if force_n > limit_n:
            self.arm.tcp.protective_stop()
            self._events.append(
                f"arm: protective stop at t={now_s:.2f} s: the hand pushed on the world with"
                f" {force_n:.1f} N (limit {limit_n:g} N)"
            )


def _body_id(model: mujoco.MjModel, name: str) -> int:
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if body_id < 0:
        raise ValueError(f"a poke names body '{name}', which the scene does not have")
    return body_id
