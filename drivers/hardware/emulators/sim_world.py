"""The MuJoCo scene behind the emulated rig, paced to the wall clock, so that a dry run of the
hardware backend grasps, rolls and feels a simulated object through the real drivers.

`SimWorld` owns a `SimBackend` for a scene and seed and steps it on its own thread, `step_s`
at a time, sim time following wall time. A machine that cannot keep up makes it run slower:
more than `MAX_LAG_S` behind, it drops the debt instead of catching up in a burst, and
`rate()` says what it held. The emulators plug into it:

- the servo bus (`servo_world`, a `ServoWorld`): each base servo's goal position and goal
  current become its finger's grip position and grip force limit through the `BaseLinkage`
  the driver uses, so a commanded force means the same on both sides; the bus reads the
  sim's base joint back as the servo's angle, velocity and current (a finger closing on an
  object saturates at its force limit, so the current stalls at the goal current). Torque
  off, or a mode that is not position based, leaves the finger limp;
- the motor boards (`finger_motors(finger)`, a board's motors): pivot and roller targets
  through the `PivotLinkage` and the `RollerGearTrain`; the sim's pivot angle, roller motor
  angle and speed come back as the motor shafts. The boards keep their own modes, watchdog
  and faults; a motor that is off holds where it was stopped;
- the UR controller (`follow_arm`): its TCP is polled over the emulator's control channel
  (`ARM_POLL_S`) and the sim's kinematic arm follows it, the controller's speed fed forward
  and the remaining error closed within `ARM_FOLLOW_S`. Contacts do not push back on the
  emulated arm: the UR emulator moves as ur_rtde commands whatever the hand touches, and a
  push on the hand above the scene's protective-stop force triggers the emulator's
  protective stop instead of the sim's own;
- the cameras (`frame_source(finger)`, `frame_stamp(finger)`): each finger's newest capture,
  at the sim camera's frame rate (or `camera_rate_hz`), B's half a frame after A's,
  rendered on the MJPEG server's thread without the sim's own JPEG round trip (the server's
  encoding is the stream's) and stamped with its capture's wall time. The real chain's
  latency (render, encode, network, decode) replaces the sim camera's modelled one.

A fault in the world's thread (the physics diverged, an exception) stops the stepping, goes
to `on_fault` (the rig silences its emulators, so the hardware backend sees its devices stop
answering and safe-stops) and is raised again by `stop()`.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from trrg_bt.drivers.hardware.config import BaseJointSettings
from trrg_bt.drivers.hardware.emulators.motor_board import EmulatedMotor
from trrg_bt.drivers.hardware.emulators.servo_bus import ServoDrive, ServoFeedback
from trrg_bt.drivers.hardware.emulators.ur_controller_process import (
    EmulatorError,
    URControllerEmulator,
)
from trrg_bt.drivers.hardware.motor_board_protocol import MotorMode, MotorTarget
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.hand import FingerCommand, FingerState, HandCommand
from trrg_bt.hand_model.limits import (
    FINGERS,
    GRIP_PAST_MIDPLANE_M,
    MAX_GRIP_FORCE_N,
    MAX_ROLLER_SPEED_RAD_S,
    PIVOT_LIMIT_RAD,
)
from trrg_bt.hand_model.linkages import BaseLinkage, PivotLinkage, RollerGearTrain
from trrg_bt.hand_model.rotations import rotation_angle, rotation_matrix, rotation_vector

STEP_S = 0.01  # the world advances this much sim time at a time (the runner's tick)
MAX_LAG_S = 0.05  # further behind the wall clock than this, the world stops catching up
ARM_POLL_S = 0.01  # how often the UR emulator's TCP is read
ARM_POLL_TIMEOUT_S = 1.0  # a UR emulator silent this long is lost: the sim's arm stays put
ARM_FOLLOW_S = 0.02  # the sim's TCP closes its error to the UR emulator's within about this
ARM_SETTLED_M = 1e-6  # a standing UR emulator this close: the sim's arm stops following
ARM_SETTLED_RAD = 1e-5
CAMERA_POLLS_PER_FRAME = 4  # the MJPEG servers look for a new capture this often per frame
_POSITION_MODES = (3, 4, 5)  # the XM430's position-based operating modes
_CURRENT_BASED_POSITION = 5
PIVOT, ROLLER = 0, 1  # a finger board's motors


class WorldFault(RuntimeError):
    """The simulated world stopped: its thread failed."""


@dataclass(frozen=True)
class WorldSnapshot:
    """The sim as its last step left it, as the hand's encoders and the arm measure it."""

    sim_time_s: float
    fingers: dict[str, FingerState]
    tcp_pose: Pose


@dataclass(frozen=True)
class _ArmReading:
    pose: Pose
    speed: tuple[float, ...]  # m/s and rad/s, base frame
    moving: bool


class SimWorld:
    """A MuJoCo scene stepped at wall-clock pace on its own thread, for the emulators.

    Build it before the emulators (they start where the sim's joints are: `servo_start_rad`,
    `start_tcp_pose`), hand them its plug-ins, `follow_arm` the UR emulator, then `start()`.
    `stop()` joins its threads, frees MuJoCo and raises a fault its thread had.
    """

    def __init__(
        self,
        scene: str = "empty",
        seed: int = 0,
        *,
        servo_ids: Mapping[str, int],
        joints: Mapping[str, BaseJointSettings],
        linkage: BaseLinkage | None = None,
        pivot: PivotLinkage | None = None,
        gears: RollerGearTrain | None = None,
        step_s: float = STEP_S,
        camera_rate_hz: float | None = None,
        on_fault: Callable[[BaseException], None] | None = None,
    ):
        """`camera_rate_hz` replaces the scene's camera frame rate (a machine whose tactile
        pipeline cannot take both cameras at it). Raises UsageError for a scene the
        simulator does not know (with a did-you-mean)."""
        from trrg_bt.drivers.sim.physics.truth import hand_contact_force_fast_n
        from trrg_bt.hooks.manager import load_plugins
        from trrg_bt.runtime.launch import make_backend

        if not 0 < step_s <= 0.05:
            raise ValueError(f"step_s must be in (0, 0.05] s, got {step_s}")
        if camera_rate_hz is not None and not 0 < camera_rate_hz <= 120:
            raise ValueError(f"camera_rate_hz must be in (0, 120] Hz, got {camera_rate_hz}")
        self.plugins = load_plugins()
        # The UR emulator's protective stop replaces the sim's own (see `_check_push`). The
        # nominal hand: what the drivers command and read is checked against the world.
        backend = make_backend(
            self.plugins,
            "sim",
            scene,
            seed,
            1.0 / step_s,
            ideal_hand=True,
            protective_stop_force_n=math.inf,
        )
        scene_config = self.plugins.scenes[scene].build("sim", seed)
        self.protective_stop_force_n = scene_config.protective_stop_force_n
        backend.start()
        backend.enable_tactile_cameras(jpeg_quality=None)
        # Two Raspberry Pis do not capture in step: B's frames fall half a frame after A's
        # (so a tick has at most one new frame to process when the rate allows). Set before
        # the first step, while each camera's next capture is still its frame 0.
        timing = scene_config.cameras
        rate_hz = camera_rate_hz or timing.frame_rate_hz
        for index, finger in enumerate(FINGERS):
            backend.devices.cameras[finger].timing = dataclasses.replace(
                timing, frame_rate_hz=rate_hz, phase_s=timing.phase_s + index * 0.5 / rate_hz
            )
        self.backend = backend
        self.scene, self.seed, self.step_s = scene, seed, step_s
        self.servo_ids = dict(servo_ids)
        self.joints = dict(joints)
        self.linkage = linkage or BaseLinkage()
        self.pivot = pivot or PivotLinkage()
        self.gears = gears or RollerGearTrain()
        self.on_fault = on_fault
        self.error: BaseException | None = None
        self.start_tcp_pose = backend.arm.tcp.pose()
        self.camera_rate_hz = rate_hz
        self._push_force_n = hand_contact_force_fast_n
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._threads: list[threading.Thread] = []
        self._arm: URControllerEmulator | None = None
        self._arm_reading: _ArmReading | None = None
        self._arm_lost: str | None = None
        self._protective_stop_why: str | None = None
        self._pushing = False
        self._drives: dict[str, ServoDrive] = {}
        self._motors: dict[tuple[str, int], SimMotor] = {}
        self._feeds = {f: _CameraFeed(backend.devices.cameras[f]) for f in FINGERS}
        self._wall_start_s: float | None = None
        self._slips = 0
        self._measure()
        self.servo_world = _SimServos(self)

    # --- what the emulators are built with ---------------------------------------------
    def servo_start_rad(self, finger: str) -> float:
        """The base servo's angle where the sim's finger starts."""
        return self._servo_feedback(finger).position_rad

    def finger_motors(self, finger: str) -> list[EmulatedMotor]:
        """The pivot and roller motors of `finger`'s board, driving and read from the sim."""
        motors = []
        for index, max_speed in (
            (PIVOT, 3.0 / self.pivot.ratio),
            (ROLLER, self.gears.motor_rad(MAX_ROLLER_SPEED_RAD_S)),
        ):
            limit = self.pivot.motor_rad(PIVOT_LIMIT_RAD) if index == PIVOT else None
            motor = SimMotor(self, finger, index, max_speed, limit)
            self._motors[(finger, index)] = motor
            motors.append(motor)
        return motors

    def frame_source(self, finger: str) -> Callable[[float], np.ndarray | None]:
        """The MJPEG server's frame source: `finger`'s newest capture rendered, None until
        there is a new one."""
        return self._feeds[finger].frame

    def frame_stamp(self, finger: str) -> Callable[[], float]:
        """The MJPEG server's timestamp clock: the wall time (epoch s) the last frame handed
        out was captured at."""
        return self._feeds[finger].stamp

    @property
    def camera_poll_hz(self) -> float:
        return CAMERA_POLLS_PER_FRAME * self.camera_rate_hz

    def follow_arm(self, arm: URControllerEmulator) -> None:
        """Make the sim's arm follow `arm`'s TCP once started (see the module docstring)."""
        self._arm = arm

    # --- life --------------------------------------------------------------------------
    def start(self) -> SimWorld:
        if self._threads:
            return self
        self._stopping.clear()
        self._wall_start_s = time.monotonic()
        self._start_thread(self._run, "sim-world")
        if self._arm is not None:
            self._start_thread(self._poll_arm, "sim-world-arm")
        return self

    def stop(self) -> None:
        """Join the threads and free MuJoCo; raises WorldFault if the world had failed.
        Safe to call twice."""
        self._stopping.set()
        for thread in self._threads:
            thread.join(timeout=10.0)
        self._threads.clear()
        if self.backend is not None:
            self.backend.close()
            self.backend = None  # the model and data go with the last reference
        error, self.error = self.error, None
        if error is not None:
            raise WorldFault(f"the simulated world failed: {_describe(error)}") from error

    def __enter__(self) -> SimWorld:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- what it holds -------------------------------------------------------------------
    def snapshot(self) -> WorldSnapshot:
        with self._lock:
            return self._snapshot

    def rate(self) -> tuple[float, float]:
        """(sim seconds, wall seconds) since `start()`: their ratio is the rate held."""
        if self._wall_start_s is None:
            return 0.0, 0.0
        return self.snapshot().sim_time_s, time.monotonic() - self._wall_start_s

    @property
    def slips(self) -> int:
        """How often the world fell more than `MAX_LAG_S` behind and gave up the debt."""
        return self._slips

    @property
    def arm_lost(self) -> str | None:
        """Why the sim's arm stopped following the UR emulator, if it did."""
        return self._arm_lost

    # --- the world's thread ---------------------------------------------------------------
    def _start_thread(self, target: Callable[[], None], name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _run(self) -> None:
        """Step whenever the wall clock has passed the next step's end."""
        try:
            assert self._wall_start_s is not None
            anchor_wall_s, anchor_sim_s = self._wall_start_s, self.backend.clock.now_s()
            while not self._stopping.is_set():
                sim_s = self.backend.clock.now_s()
                late_s = time.monotonic() - (anchor_wall_s + sim_s + self.step_s - anchor_sim_s)
                if late_s < 0:
                    self._stopping.wait(-late_s)
                    continue
                if late_s > MAX_LAG_S:  # the machine cannot keep up: run slower from here
                    anchor_wall_s += late_s
                    self._slips += 1
                self._step()
        except BaseException as error:  # the rig is told; stop() raises it
            self.error = error
            if self.on_fault is not None:
                self.on_fault(error)

    def _step(self) -> None:
        backend = self.backend
        with self._lock:
            command = self._hand_command()
        backend.hand.write_command(command)
        self._follow(self._arm_reading)
        backend.step(self.step_s)
        backend.command_log.clear()  # the sim's log is for its own tests: not kept here
        backend.check_faults()
        self._check_push()
        self._measure()

    def _hand_command(self) -> HandCommand:
        """The emulators' latest goals as the sim hand's command (called under the lock)."""
        fingers = {}
        for finger in FINGERS:
            now = self._snapshot.fingers[finger]
            grip_m, force_n = self._grip_goal(finger, now)
            pivot_rad, roller_rad_s, roller_rad = self._motor_goals(finger, now)
            fingers[finger] = FingerCommand(grip_m, force_n, pivot_rad, roller_rad_s, roller_rad)
        return HandCommand(fingers)

    def _grip_goal(self, finger: str, now: FingerState) -> tuple[float, float]:
        """The servo's goal position and current as grip position (m) and force limit (N)."""
        drive = self._drives.get(finger)
        if drive is None or not drive.torque_on or drive.operating_mode not in _POSITION_MODES:
            return now.grip_position_m, 0.0  # limp: the motor exerts nothing
        joint, linkage = self.joints[finger], self.linkage
        link_rad = joint.opening_sign * (drive.goal_position_rad - joint.closed_rad)
        past_close_m = linkage.closed_position_m - GRIP_PAST_MIDPLANE_M
        least_rad = linkage.goal_link_angle_rad(past_close_m)  # a goal past full close
        goal_m = linkage.position_m(min(max(link_rad, least_rad), linkage.max_link_angle_rad))
        push_a = drive.current_limit_a
        if drive.operating_mode == _CURRENT_BASED_POSITION:
            push_a = min(abs(drive.goal_current_a), drive.current_limit_a)
        link_now_rad = self._link_angle_rad(now.grip_position_m)
        if linkage.input_link_m * math.cos(link_now_rad) <= 1e-9:  # at the four-bar's dead
            return goal_m, MAX_GRIP_FORCE_N if push_a > 0 else 0.0  # point: any torque holds
        force_n = linkage.force_from_current_n(push_a, link_now_rad)
        return goal_m, min(force_n, MAX_GRIP_FORCE_N)

    def _motor_goals(self, finger: str, now: FingerState) -> tuple[float, float, float | None]:
        """(pivot angle, roller speed, roller angle or None) from the board's motors."""
        pivot_rad = now.pivot_rad
        motor = self._motors.get((finger, PIVOT))
        if motor is not None:
            mode, target = motor.wanted
            if mode == MotorMode.VELOCITY:
                pivot_rad += self.pivot.pivot_rad(target.velocity_rad_s) * self.step_s
            else:  # position, or off: held where it was stopped
                pivot_rad = self.pivot.pivot_rad(target.position_rad)
        pivot_rad = min(max(pivot_rad, -PIVOT_LIMIT_RAD), PIVOT_LIMIT_RAD)
        roller_rad_s, roller_rad = 0.0, None
        motor = self._motors.get((finger, ROLLER))
        if motor is not None:
            mode, target = motor.wanted
            if mode == MotorMode.VELOCITY:
                top = motor.max_speed_rad_s
                roller_rad_s = self.gears.roller_rad(max(-top, min(top, target.velocity_rad_s)))
            elif mode == MotorMode.POSITION:
                roller_rad = self.gears.roller_rad(target.position_rad)
        return pivot_rad, roller_rad_s, roller_rad

    def _follow(self, reading: _ArmReading | None) -> None:
        """Steer the sim's TCP onto the UR emulator's: its speed plus the error over
        `ARM_FOLLOW_S`; a standing controller reached, the sim's arm stops."""
        arm, tcp = self.backend.arm, self.backend.arm.tcp
        if reading is None:  # not read yet, or the UR emulator is lost: stand still
            if tcp.moving:
                arm.stop(20.0)
            return
        arm, tcp = self.backend.arm, self.backend.arm.tcp
        error_m = np.asarray(reading.pose.position_m) - tcp.position_m
        turn = rotation_matrix(reading.pose.rotation_rad) @ tcp.rotation.T  # base frame
        if not reading.moving and (
            np.linalg.norm(error_m) < ARM_SETTLED_M and rotation_angle(turn) < ARM_SETTLED_RAD
        ):
            if tcp.moving:
                arm.stop(20.0)
            return
        linear = np.asarray(reading.speed[:3]) + error_m / ARM_FOLLOW_S
        angular = np.asarray(reading.speed[3:]) + rotation_vector(turn) / ARM_FOLLOW_S
        arm.speed_linear((*linear.tolist(), *angular.tolist()), 5.0)

    def _check_push(self) -> None:
        """A push on the hand past the scene's limit stops the UR emulator protectively."""
        force_n = self._push_force_n(self.backend.scene, self.backend.data)
        pushing = force_n > self.protective_stop_force_n
        if pushing and not self._pushing:
            self._protective_stop_why = (
                f"the hand pushed on the simulated world with {force_n:.1f} N"
                f" (limit {self.protective_stop_force_n:g} N)"
            )
        self._pushing = pushing

    def _measure(self) -> None:
        """Take the sim's joints and captures as the emulators will read them."""
        backend = self.backend
        data = backend.data
        fingers = {f: backend.hand.finger_state(f) for f in FINGERS}
        servo = {}
        motors = {}
        for finger, state in fingers.items():
            ids = backend.scene.fingers[finger]
            servo[finger] = self._servo_from(finger, state, float(data.qvel[ids.grip_dof]))
            pivot_rad = min(max(state.pivot_rad, -PIVOT_LIMIT_RAD), PIVOT_LIMIT_RAD)
            motors[(finger, PIVOT)] = (
                self.pivot.motor_rad(pivot_rad),
                float(data.qvel[ids.pivot_dof]) / self.pivot.ratio,
            )
            motors[(finger, ROLLER)] = (
                self.gears.motor_rad(state.roller_angle_rad),
                self.gears.motor_rad(state.roller_velocity_rad_s),
            )
        now_s = backend.clock.now_s()
        snapshot = WorldSnapshot(now_s, fingers, backend.arm.tcp.pose())
        with self._lock:
            self._snapshot = snapshot
            self._servo = servo
            self._motor_shafts = motors
        wall_s = time.time()
        for finger, camera in backend.devices.cameras.items():
            if camera.truth and camera.truth[-1] is not self._feeds[finger].newest:
                capture = camera.truth[-1]  # stamped once: the step it was taken in
                self._feeds[finger].publish(capture, wall_s - (now_s - capture.capture_time_s))

    def _servo_from(self, finger: str, state: FingerState, grip_m_s: float) -> ServoFeedback:
        """The base servo's angle, velocity and current for the sim finger's state."""
        joint, linkage = self.joints[finger], self.linkage
        link_rad = self._link_angle_rad(state.grip_position_m)
        lever_m = linkage.input_link_m * math.cos(link_rad)
        link_rad_s = grip_m_s / lever_m if lever_m > 1e-9 else 0.0
        closing_a = linkage.current_a(state.grip_force_n, link_rad)
        return ServoFeedback(
            joint.closed_rad + joint.opening_sign * link_rad,
            joint.opening_sign * link_rad_s,
            -joint.opening_sign * closing_a,
        )

    def _link_angle_rad(self, grip_m: float) -> float:
        linkage = self.linkage
        return linkage.link_angle_rad(
            min(max(grip_m, linkage.closed_position_m), linkage.max_position_m)
        )

    # --- the arm's poller --------------------------------------------------------------
    def _poll_arm(self) -> None:
        """Read the UR emulator's TCP every `ARM_POLL_S`; pass on a protective stop."""
        arm = self._arm
        assert arm is not None
        next_s = time.monotonic()
        while not self._stopping.is_set():
            try:
                why, self._protective_stop_why = self._protective_stop_why, None
                if why is not None:
                    arm.protective_stop(why)
                state = arm.request("state", timeout_s=ARM_POLL_TIMEOUT_S)
            except EmulatorError as error:  # gone or hung: not the world's fault
                self._arm_lost = str(error)
                self._arm_reading = None
                return
            self._arm_reading = _ArmReading(
                Pose.from_list(state["tcp_pose"]), tuple(state["tcp_speed"]), state["moving"]
            )
            next_s += ARM_POLL_S
            self._stopping.wait(max(0.0, next_s - time.monotonic()))

    # --- for the plug-ins -----------------------------------------------------------------
    def _servo_feedback(self, finger: str) -> ServoFeedback:
        with self._lock:
            return self._servo[finger]

    def _exchange_servos(self, drives: dict[str, ServoDrive]) -> dict[str, ServoFeedback]:
        with self._lock:
            self._drives.update(drives)
            return dict(self._servo)

    def _motor_shaft(self, finger: str, index: int) -> tuple[float, float]:
        with self._lock:
            return self._motor_shafts[(finger, index)]


class _SimServos:
    """The `ServoWorld` of the servo bus emulator: the sim's base joints."""

    def __init__(self, world: SimWorld):
        self._world = world
        self._fingers = {servo_id: finger for finger, servo_id in world.servo_ids.items()}

    def add_servo(self, servo_id: int, position_rad: float) -> None:
        """Only the rig's base servos; they stand where the sim's fingers are."""
        if servo_id not in self._fingers:
            known = ", ".join(str(i) for i in sorted(self._fingers))
            raise ValueError(f"servo ID {servo_id} drives no finger of the sim (IDs {known})")

    def step(self, now_s: float, drives: dict[int, ServoDrive]) -> dict[int, ServoFeedback]:
        feedback = self._world._exchange_servos(
            {self._fingers[servo_id]: drive for servo_id, drive in drives.items()}
        )
        return {servo_id: feedback[self._fingers[servo_id]] for servo_id in drives}


class SimMotor(EmulatedMotor):
    """A board's motor whose shaft is a joint of the sim: `advance` leaves the motor's mode
    and target for the world and reads the shaft back, instead of moving a model of its own.
    """

    def __init__(
        self,
        world: SimWorld,
        finger: str,
        index: int,
        max_speed_rad_s: float,
        limit_rad: float | None = None,
    ):
        super().__init__(max_speed_rad_s, limit_rad)
        self._world = world
        self.finger, self.index = finger, index
        self.position_rad, self.velocity_rad_s = world._motor_shaft(finger, index)
        self.hold()

    @property
    def wanted(self) -> tuple[MotorMode, MotorTarget]:
        """What the board asks of the shaft: off (or in error) holds the stopped target."""
        on = self.mode != MotorMode.OFF and not self.errors
        return (self.mode if on else MotorMode.OFF), self.target

    def advance(self, dt_s: float) -> None:
        if dt_s > 0:
            self.position_rad, self.velocity_rad_s = self._world._motor_shaft(
                self.finger, self.index
            )


class _CameraFeed:
    """One finger's newest capture, handed to its MJPEG server once, rendered there."""

    def __init__(self, camera):
        self._camera = camera
        self._newest = None  # (capture, wall stamp), replaced whole by the world's thread
        self._sent_sequence = -1
        self._stamp_s = 0.0

    @property
    def newest(self):
        newest = self._newest
        return None if newest is None else newest[0]

    def publish(self, capture, stamp_s: float) -> None:
        self._newest = (capture, stamp_s)

    def frame(self, t_s: float) -> np.ndarray | None:
        newest = self._newest
        if newest is None or newest[0].sequence == self._sent_sequence:
            return None
        capture, self._stamp_s = newest
        self._sent_sequence = capture.sequence
        return self._camera.render(capture)

    def stamp(self) -> float:
        return self._stamp_s


def _describe(error: BaseException) -> str:
    return str(error) or type(error).__name__
