"""The UR5e arm through ur_rtde: the HAL `Arm` on `RTDEReceiveInterface` (state, once per
tick) and `RTDEControlInterface` (commands, through the control script it uploads).

Start-up, in two steps:

- `open()` connects what only observes. ur_rtde's constructors block, holding the GIL,
  while a host that accepted the connection stays silent, so `open()` first asks the
  controller's three ports itself within `connect_timeout_s` (`ur_probe`); only a
  controller that answered is handed to `RTDEReceiveInterface`, whose remaining waits
  ur_rtde bounds itself (its receive thread gives up after 2.5 s of silence).
- `check()` verifies the robot can be controlled (Remote Control on, not protectively or
  emergency stopped, robot mode RUNNING) and only then constructs `RTDEControlInterface`,
  because that constructor uploads and starts a program on the controller; in Local
  Control or in a protective stop it would refuse or wait out its own 5 s timeout with a
  message that does not say how to fix it. The first `read()` (or command) then arms the
  RTDE watchdog (`watchdog_hz`): if this process stops kicking it (each `read()` does),
  the controller stops the program and with it the arm.

While running, `read()` raises DriverFault for a protective or emergency stop in the
safety status bits, a lost RTDE connection (either interface), a stream that stopped
(no new controller timestamp for `stale_s`), or the control script no longer running.

Commands go to the threads of ur_rtde's control script; URScript lets one thread control
the robot at a time, so a command in another mode first ends the current one (a twist
brakes to a standstill and its thread is stopped, a running move is stopped), waiting
with our own timeout: ur_rtde's own waits for a command to finish last up to 300 s and
ignore a lost connection, so its blocking calls are made only once they return at once.

What ur_rtde 1.6.5 does that this driver cannot change: when the controller drops the
RTDE connection but stays reachable, `RTDEControlInterface` reconnects by itself from its
receive thread and, as that thread's reconnect flag is never cleared, reconnects again
and again, each time starting one more receive thread; against the emulator this crashed
the process (SIGSEGV) within 1.4 s in one run of three. `read()` reports the loss (the
receive interface does not reconnect) but cannot stop that thread.

Limits (`trrg_bt.hand_model.limits`), as the simulated arm applies them: speeds,
accelerations and twists above a MAX_TCP_* limit are clipped to it; non-positive or
non-finite values and targets beyond the UR5e's reach are refused (ValueError); servo
targets are approached at most MAX_TCP_SPEED_M_S (and MAX_TCP_ROTATION_SPEED_RAD_S) per
servo period, so a far target is tracked at the speed limit rather than jumped to.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from typing import TYPE_CHECKING

import numpy as np
import rtde_control
import rtde_receive
from dashboard_client import DashboardClient

from trrg_bt.drivers.hardware.ur_codes import (
    ROBOT_MODE_RUNNING,
    ROBOT_MODES,
    RUNTIME_PLAYING,
    safety_problem,
)
from trrg_bt.drivers.hardware.ur_probe import probe_controller
from trrg_bt.drivers.rate_limit import move_toward_vector
from trrg_bt.drivers.tcp_motion import (
    MAX_STOP_DECEL_M_S2,
    WRIST_ACCEL_RAD_S2,
    clamped_norm,
    positive_limited,
    reachable_target,
)
from trrg_bt.errors import DriverFault, StartupError
from trrg_bt.hal.arm import Arm, ArmState, Pose
from trrg_bt.hal.clock import Clock, WallClock
from trrg_bt.hand_model.limits import (
    MAX_TCP_ACCEL_M_S2,
    MAX_TCP_ROTATION_SPEED_RAD_S,
    MAX_TCP_SPEED_M_S,
)
from trrg_bt.hand_model.rotations import rotate_toward, rotation_matrix, rotation_vector

if TYPE_CHECKING:
    from trrg_bt.drivers.hardware.config import ArmSettings

log = logging.getLogger(__name__)

RECEIVE_VARIABLES = [
    "timestamp",
    "actual_TCP_pose",
    "actual_TCP_speed",
    "actual_q",
    "robot_mode",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
]
# After a command that waits for the script to finish it, ur_rtde clears the command
# register and the script signals ready in a frame or two; a next command meanwhile
# spins in ur_rtde until that signal, on ur_rtde's own view of the script, which a dead
# link freezes (3 s, or 300 s for a command's end). So a next command waits, with our
# bound, until the controller's clock has moved on this far since the last one returned.
READY_AFTER_S = 0.008  # four 500 Hz frames of controller time
READY_TIMEOUT_S = 0.05
WRIST_LIMIT_RAD = 2 * math.pi  # the UR5e's last joint turns +-360 degrees
UR_JOINT_VELOCITY_MAX = 3.14  # ur_rtde refuses faster joint moves
SERVO_LOOKAHEAD_S = 0.1
SERVO_GAIN = 300.0
_LINEAR_STILL_M_S, _ANGULAR_STILL_RAD_S = 1e-4, 1e-3  # slower than this is standing still
# The controller samples its RTDE inputs once per 2 ms frame, so of two register writes
# in one frame only the last counts: a watchdog kick (command register 0) right after a
# speedL or servoL would erase it before the control script saw it. Any command counts
# as a kick, so `read()` kicks only when nothing was sent for this long.
KICK_GAP_S = 0.008


class URArm(Arm):
    """The UR5e carrying the hand, through ur_rtde 1.6.

    `host`: the controller's address. `servo_period_s`: how often `servo_pose` is called
    (the tick period): each servo setpoint is held that long and moves at most
    MAX_TCP_SPEED_M_S times it. `watchdog_hz`: the slowest rate `read()` may be called
    at before the controller stops the arm (0: no watchdog). `stale_s`: how long the
    controller's timestamp may stand still before the stream counts as stalled.
    """

    def __init__(
        self,
        host: str,
        *,
        rtde_frequency_hz: float = 500.0,
        connect_timeout_s: float = 5.0,
        servo_period_s: float = 0.01,
        watchdog_hz: float = 10.0,
        stale_s: float = 0.2,
        clock: Clock | None = None,
    ):
        self.host = host
        self.rtde_frequency_hz = rtde_frequency_hz
        self.connect_timeout_s = connect_timeout_s
        self.servo_period_s = servo_period_s
        self.watchdog_hz = watchdog_hz
        self.stale_s = stale_s
        self._clock = clock
        self._receive: rtde_receive.RTDEReceiveInterface | None = None
        self._control: rtde_control.RTDEControlInterface | None = None
        self._mode = "idle"  # idle, move, wrist, stopping, speed, servo
        self._twist_nonzero = False
        self._servo_setpoint: Pose | None = None
        self._last_stamp: float | None = None
        self._stamp_seen_at = 0.0
        self._sent_at = 0.0  # when a command last went to the controller (time.monotonic)
        self._watchdog_armed = False
        self._stamp_at_command: float | None = None  # controller time a waited command returned
        self.polyscope_version = ""

    @classmethod
    def from_settings(cls, settings: ArmSettings, **options: object) -> URArm:
        """The arm as the hardware file's `arm:` section describes it."""
        return cls(
            settings.host,
            rtde_frequency_hz=settings.rtde_frequency_hz,
            connect_timeout_s=settings.connect_timeout_s,
            watchdog_hz=settings.watchdog_hz,
            **options,  # type: ignore[arg-type]
        )

    # --- lifecycle ---------------------------------------------------------------------
    def open(self) -> None:
        """Connect the receive interface, after asking the controller with our timeout."""
        if self._receive is not None:
            return
        self.polyscope_version = probe_controller(self.host, self.connect_timeout_s)
        try:
            receive = rtde_receive.RTDEReceiveInterface(
                self.host, self.rtde_frequency_hz, RECEIVE_VARIABLES
            )
        except RuntimeError as error:
            raise StartupError(
                f"UR5e at {self.host}: ur_rtde could not set up RTDE ({error}); check that no"
                " other program holds the controller's RTDE connection, then retry"
            ) from error
        if not receive.isConnected():
            raise StartupError(
                f"UR5e at {self.host}: the controller accepted RTDE but sent no data; restart"
                " the controller (or PolyScope) and retry"
            )
        self._receive = receive
        self._clock = self._clock or WallClock()

    def check(self) -> None:
        """Verify the robot can be controlled, then start ur_rtde's control script."""
        if not self._rx.isConnected():
            raise StartupError(
                f"UR5e at {self.host}: the RTDE connection closed since open(); check the"
                " controller and the network, then retry"
            )
        if not self._dashboard_says_remote_control():
            raise StartupError(
                f"UR5e at {self.host} is in Local Control, so it ignores programs sent over"
                " the network: switch the teach pendant to Remote Control (the icon at the top"
                " right of PolyScope; enable it under Settings > System > Remote Control)"
            )
        problem = safety_problem(self._rx.getSafetyStatusBits())
        if problem is not None:
            raise StartupError(f"UR5e at {self.host}: {problem[0]}; {problem[1]}")
        mode = self._rx.getRobotMode()
        if mode != ROBOT_MODE_RUNNING:
            raise StartupError(
                f"UR5e at {self.host} is {ROBOT_MODES.get(mode, mode)}, not RUNNING: power it"
                " on and release the brakes on the teach pendant (or send the dashboard"
                " commands 'power on', then 'brake release')"
            )
        if self._control is None:
            try:
                self._control = rtde_control.RTDEControlInterface(
                    self.host,
                    self.rtde_frequency_hz,
                    rtde_control.RTDEControlInterface.FLAG_UPLOAD_SCRIPT,
                )
            except RuntimeError as error:
                raise StartupError(
                    f"UR5e at {self.host}: ur_rtde could not start its control script"
                    f" ({error}); check Remote Control and the safety state on the teach"
                    " pendant, and that no other program controls the robot"
                ) from error
        # The control interface saw its script start; the receive interface's own stream
        # may lag behind by a package or two (more on a loaded machine).
        deadline = time.monotonic() + 1.0
        while self._rx.getRuntimeState() != RUNTIME_PLAYING or not self._control.isProgramRunning():
            if time.monotonic() > deadline:
                raise StartupError(
                    f"UR5e at {self.host}: ur_rtde's control script is not running after"
                    " upload; look for a popup on the teach pendant"
                )
            time.sleep(0.002)
        self._watchdog_armed = False  # armed by the first read(): the ticks kick it
        self._sent_at = time.monotonic()
        self._stamp_at_command = self._rx.getTimestamp()  # the constructor cleared the register
        self._mode = "idle"

    def close(self) -> None:
        """Stop the control script and let both interfaces go; safe to call twice.

        stopScript is sent only over a live link: on a dead one ur_rtde would wait up to
        300 s for the script to report it stopped; the controller's RTDE watchdog, no
        longer kicked, stops the program instead. Dropping an interface runs ur_rtde's
        destructor, which disconnects (joins its receive thread, closes its sockets), then
        sleeps 0.5 s holding the GIL. After a link died silently that join first waits out
        ur_rtde's own 2.5 s read deadline and a reconnection attempt (the dashboard's 2 s
        connect timeout): up to about 5 s.
        """
        control, self._control = self._control, None
        if control is not None:
            try:
                if self._link_alive(control):
                    control.stopScript()
            except RuntimeError as error:
                log.warning("UR5e at %s: stopScript failed while closing: %s", self.host, error)
            _let_go(control)
        receive, self._receive = self._receive, None
        if receive is not None:
            _let_go(receive)
        self._mode = "idle"

    # --- state -------------------------------------------------------------------------
    def read(self) -> ArmState:
        self._check_links()
        try:
            pose = self._rx.getActualTCPPose()
            speed = self._rx.getActualTCPSpeed()
        except RuntimeError as error:
            raise DriverFault(f"UR5e at {self.host}: reading its state failed: {error}") from error
        moving = False
        if self._control is not None:
            self._kick_if_due()
            running = self._async_running()
            if self._mode in ("move", "wrist", "stopping") and not running:
                self._mode = "idle"
            servoing = self._mode == "servo"
            moving = running or servoing or (self._mode == "speed" and self._twist_nonzero)
        moving = moving or not _still(speed)
        assert self._clock is not None
        return ArmState(
            stamp_s=self._clock.now_s(),
            tcp_pose=Pose.from_list(pose),
            tcp_speed=tuple(speed),
            moving=moving,
            protective_stop=False,  # a protective stop raises DriverFault (_check_links)
        )

    # --- commands ----------------------------------------------------------------------
    def move_linear(self, pose: Pose, speed_m_s: float, accel_m_s2: float) -> None:
        reachable_target(pose, "move_linear target")
        speed_m_s = positive_limited("move_linear speed_m_s", speed_m_s, MAX_TCP_SPEED_M_S)
        accel_m_s2 = positive_limited("move_linear accel_m_s2", accel_m_s2, MAX_TCP_ACCEL_M_S2)
        self._ready_control()
        self._leave_mode("move", accel_m_s2)
        self._call("moveL", pose.as_list(), speed_m_s, accel_m_s2, True)
        self._mode = "move"

    def speed_linear(self, twist: tuple[float, ...], accel_m_s2: float) -> None:
        if len(twist) != 6 or not all(math.isfinite(v) for v in twist):
            raise ValueError(f"speed_linear twist needs 6 finite numbers, got {twist!r}")
        accel_m_s2 = positive_limited("speed_linear accel_m_s2", accel_m_s2, MAX_TCP_ACCEL_M_S2)
        linear = clamped_norm(np.array(twist[:3], dtype=float), MAX_TCP_SPEED_M_S)
        angular = clamped_norm(np.array(twist[3:], dtype=float), MAX_TCP_ROTATION_SPEED_RAD_S)
        xd = [*linear.tolist(), *angular.tolist()]
        self._ready_control()
        self._leave_mode("speed", accel_m_s2)
        self._call("speedL", xd, accel_m_s2, 0.0, realtime=True)
        self._mode = "speed"
        self._twist_nonzero = any(v != 0.0 for v in xd)

    def servo_pose(self, pose: Pose) -> None:
        target = reachable_target(pose, "servo_pose target")
        self._ready_control()
        self._leave_mode("servo", MAX_TCP_ACCEL_M_S2)
        start = self._servo_setpoint if self._mode == "servo" else None
        if start is None:
            start = Pose.from_list(self._rx.getActualTCPPose())
        position = move_toward_vector(
            np.array(start.position_m), target, MAX_TCP_SPEED_M_S * self.servo_period_s
        )
        rotation = rotate_toward(
            rotation_matrix(start.rotation_rad),
            rotation_matrix(pose.rotation_rad),
            MAX_TCP_ROTATION_SPEED_RAD_S * self.servo_period_s,
        )
        setpoint = Pose(tuple(position.tolist()), tuple(rotation_vector(rotation).tolist()))
        self._call(
            "servoL",
            setpoint.as_list(),
            0.5,  # speed and acceleration: checked by ur_rtde, unused by servoj
            0.5,
            self.servo_period_s,
            SERVO_LOOKAHEAD_S,
            SERVO_GAIN,
            realtime=True,
        )
        self._mode = "servo"
        self._servo_setpoint = setpoint

    def rotate_wrist(self, angle_rad: float, speed_rad_s: float) -> None:
        if not math.isfinite(angle_rad):
            raise ValueError(f"rotate_wrist angle_rad must be finite, got {angle_rad}")
        speed_rad_s = positive_limited(
            "rotate_wrist speed_rad_s",
            speed_rad_s,
            min(MAX_TCP_ROTATION_SPEED_RAD_S, UR_JOINT_VELOCITY_MAX),
        )
        self._ready_control()
        q = list(self._rx.getActualQ())
        target = q[5] + angle_rad
        if abs(target) > WRIST_LIMIT_RAD:
            raise ValueError(
                f"rotate_wrist by {angle_rad:.3f} rad would take the last wrist joint from"
                f" {q[5]:.3f} to {target:.3f} rad, beyond its +-2 pi range"
            )
        self._leave_mode("wrist", WRIST_ACCEL_RAD_S2)
        q[5] = target
        self._call("moveJ", q, speed_rad_s, WRIST_ACCEL_RAD_S2, True)
        self._mode = "wrist"

    def stop(self, decel_m_s2: float = 2.0) -> None:
        """Decelerate at `decel_m_s2` (rad/s^2 for a wrist turn) and return at once.

        After a protective stop, or once the control script has stopped, there is nothing
        to stop (the controller has halted the arm) and this returns quietly, so the
        runner's safe stop can call it; a lost link still raises DriverFault.
        """
        decel_m_s2 = positive_limited("stop decel_m_s2", decel_m_s2, MAX_STOP_DECEL_M_S2)
        if self._control is None:
            return  # nothing was ever commanded
        if self._rx.isConnected() and (
            self._rx.isProtectiveStopped() or self._rx.getRuntimeState() != RUNTIME_PLAYING
        ):
            return  # halted by the controller, or by its program's end
        self._check_links()
        if self._mode == "speed":
            self._call("speedL", [0.0] * 6, decel_m_s2, 0.0, realtime=True)
            self._twist_nonzero = False
        elif self._mode == "servo":
            self._servo_setpoint = None  # the last setpoint is at most a servo period ahead
            self._mode = "servo_stopping"
        elif self._mode in ("move", "wrist") and self._async_running():
            if self._mode == "wrist":
                self._call("stopJ", decel_m_s2, True)
            else:
                self._call("stopL", decel_m_s2, True)
            self._mode = "stopping"

    # --- helpers -------------------------------------------------------------------------
    def _leave_mode(self, next_mode: str, decel: float) -> None:
        """End what the control script's threads are doing before a `next_mode` command.

        URScript lets one thread control the robot at a time: a motion command from
        another thread while one moves the arm stops the program ("Another thread is
        already controlling the robot"). ur_rtde's speed and servo threads loop until
        speedStop/servoStop; its move and stop threads run until their motion ends. The
        braking itself is waited for here, with our timeout and link checks, so that the
        ur_rtde calls that block (speedStop, servoStop, a synchronous stopL) are only made
        once the arm stands still and return within a frame or two: ur_rtde's own wait
        for a command to finish has a 300 s timeout and ignores a lost connection.
        """
        mode = self._mode
        if mode == next_mode and mode in ("speed", "servo"):
            return
        if mode == "servo_stopping" and next_mode == "servo":
            self._mode = "servo"  # the servo thread still runs: just stream again
            return
        if mode == "speed":
            if self._twist_nonzero:
                self._call("speedL", [0.0] * 6, decel, 0.0, realtime=True)
                self._twist_nonzero = False
            self._await(self._standing_still, decel, "the twist to brake")
            self._call("speedStop", decel)
        elif mode in ("servo", "servo_stopping"):
            self._await(self._standing_still, decel, "the arm to reach its servo target")
            self._call("servoStop", decel)
        elif mode in ("move", "wrist", "stopping") and self._async_running():
            if mode == "stopping" or next_mode in ("speed", "servo"):
                if mode != "stopping":
                    self._call("stopL", decel, True)
                self._await(lambda: not self._async_running(), decel, "the arm to stop")
        self._mode = "idle"
        self._servo_setpoint = None

    def _await(self, done, decel: float, what: str) -> None:
        """Poll (kicking the watchdog) until `done()`; bounded by the braking time."""
        speed = self._rx.getActualTCPSpeed()
        timeout_s = math.sqrt(sum(v * v for v in speed)) / decel + 1.0
        deadline = time.monotonic() + timeout_s
        while True:
            self._check_links()
            if done():
                return
            if time.monotonic() > deadline:
                raise DriverFault(f"UR5e at {self.host}: waited {timeout_s:.1f} s for {what}")
            self._kick_if_due()
            time.sleep(0.002)

    def _standing_still(self) -> bool:
        return _still(self._rx.getActualTCPSpeed())

    def _kick_if_due(self) -> None:
        """Kick the RTDE watchdog, arming it first; the other devices' start-up checks
        run between `check()` and the first tick, so it is armed only once ticks come.
        A kick is skipped while the script is not ready (a frame after a command)."""
        if self.watchdog_hz <= 0:
            return
        assert self._control is not None
        if not self._watchdog_armed:
            self._call("setWatchdog", self.watchdog_hz)
            self._watchdog_armed = True
        elif time.monotonic() - self._sent_at >= KICK_GAP_S and self._script_ready():
            self._call("kickWatchdog", realtime=True)

    def _script_ready(self) -> bool:
        """The controller's clock has moved on READY_AFTER_S since the last waited command."""
        if self._stamp_at_command is None:
            return True
        assert self._receive is not None
        if self._receive.getTimestamp() - self._stamp_at_command < READY_AFTER_S:
            return False
        self._stamp_at_command = None
        return True

    def _await_ready(self) -> None:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not self._script_ready():
            if time.monotonic() > deadline:
                raise DriverFault(
                    f"UR5e at {self.host}: the controller's clock did not move on within"
                    f" {READY_TIMEOUT_S * 1000:.0f} ms of the last command: the controller or"
                    " the network hangs"
                )
            time.sleep(0.001)
            self._check_links()

    def _async_running(self) -> bool:
        """ur_rtde's move or stop thread runs (bit 15 of the async progress register)."""
        assert self._control is not None
        try:
            return self._control.getAsyncOperationProgressEx().isAsyncOperationRunning()
        except RuntimeError as error:
            raise DriverFault(f"UR5e at {self.host}: reading its state failed: {error}") from error

    def _ready_control(self) -> None:
        if self._control is None:
            raise DriverFault(f"UR5e at {self.host}: commanded before check() started control")
        self._check_links()
        if not self._watchdog_armed:
            self._kick_if_due()

    def _call(self, command: str, *args: object, realtime: bool = False) -> None:
        """`RTDEControlInterface.<command>(*args)`, once the control script is ready for it.

        ur_rtde waits for the script to finish the non-`realtime` ones (all but speedL,
        servoL and the watchdog kick). No interface is held in a local variable here or in
        the other methods that raise, so a fault's traceback does not keep it alive.
        The links are checked just before the call: ur_rtde's receive thread rebuilds the
        control socket while it reconnects, and a command sent then can crash the process
        (SIGSEGV, seen once in the suite with the emulator killed mid-tick).
        """
        self._await_ready()
        self._check_links()
        try:
            ok = getattr(self._control, command)(*args) is not False  # stopL/stopJ: None
        except RuntimeError as error:  # a link lost mid-command: ur_rtde tried to reconnect
            self._check_links()
            raise DriverFault(f"UR5e at {self.host}: {command} failed: {error}") from error
        self._sent_at = time.monotonic()
        if not ok:  # ur_rtde's commands return False when the controller did not take them
            self._check_links()  # names the cause: a stop, a lost link, the script's end
            raise DriverFault(
                f"UR5e at {self.host}: {command} was not acknowledged by the control script in time"
            )
        if not realtime:
            self._stamp_at_command = self._rx.getTimestamp()

    def _check_links(self) -> None:
        """DriverFault unless both links are up, fresh, the robot is safe and the script runs."""
        if not self._rx.isConnected():
            raise DriverFault(
                f"UR5e at {self.host}: the RTDE connection is lost (the controller closed it or"
                " the network failed); the arm's state is unknown: check the controller and the"
                " network cable"
            )
        if self._control is not None and not self._control.isConnected():
            raise DriverFault(
                f"UR5e at {self.host}: the RTDE control connection is lost; the arm's state is"
                " unknown: check the controller and the network cable"
            )
        try:
            stamp = self._rx.getTimestamp()
            bits = self._rx.getSafetyStatusBits()
            runtime = self._rx.getRuntimeState()
        except RuntimeError as error:
            raise DriverFault(f"UR5e at {self.host}: reading its state failed: {error}") from error
        now = time.monotonic()
        if stamp != self._last_stamp:
            self._last_stamp, self._stamp_seen_at = stamp, now
        elif now - self._stamp_seen_at > self.stale_s:
            raise DriverFault(
                f"UR5e at {self.host}: no new RTDE data for {now - self._stamp_seen_at:.2f} s"
                f" (controller time stuck at {stamp:.3f} s): the controller or the network hangs"
            )
        problem = safety_problem(bits)
        if problem is not None:
            raise DriverFault(
                f"UR5e at {self.host}: {problem[0]}; the arm has halted. {problem[1]}"
            )
        if self._control is not None and runtime != RUNTIME_PLAYING:
            raise DriverFault(
                f"UR5e at {self.host}: ur_rtde's control script stopped running (runtime state"
                f" {runtime}): stopped on the teach pendant, by the RTDE watchdog (reads more"
                f" than {1 / self.watchdog_hz if self.watchdog_hz else 0:g} s apart) or by a"
                " script error; see the controller log"
            )

    def _link_alive(self, control: rtde_control.RTDEControlInterface) -> bool:
        receive = self._receive
        if receive is None or not receive.isConnected() or not control.isConnected():
            return False
        stamp = receive.getTimestamp()
        if stamp != self._last_stamp:
            self._last_stamp, self._stamp_seen_at = stamp, time.monotonic()
        return time.monotonic() - self._stamp_seen_at <= self.stale_s

    @property
    def _rx(self) -> rtde_receive.RTDEReceiveInterface:
        """The receive interface (used as a temporary, never kept in a local: see _call)."""
        if self._receive is None:
            raise DriverFault(f"UR5e at {self.host}: used before open()")
        return self._receive

    def _dashboard_says_remote_control(self) -> bool:
        dashboard = DashboardClient(self.host)
        try:
            dashboard.connect(int(self.connect_timeout_s * 1000))
            self.polyscope_version = dashboard.polyscopeVersion()
            return dashboard.isInRemoteControl()
        except RuntimeError as error:
            raise StartupError(
                f"UR5e at {self.host}: the dashboard server did not answer ({error}); check"
                " that the controller has booted"
            ) from error
        finally:
            dashboard.disconnect()


def _let_go(interface: object) -> None:
    """Disconnect an interface now: by its destructor if nothing else holds it (a
    traceback of an earlier fault may), else explicitly."""
    if sys.getrefcount(interface) > 3:  # this argument, the caller's local, getrefcount's
        interface.disconnect()  # type: ignore[attr-defined]


def _still(speed: list[float]) -> bool:
    linear = math.sqrt(sum(v * v for v in speed[:3]))
    angular = math.sqrt(sum(v * v for v in speed[3:]))
    return linear <= _LINEAR_STILL_M_S and angular <= _ANGULAR_STILL_RAD_S
