"""`HardwareBackend`: the real TRRG hand, UR5e and tactile cameras, as the hardware file
describes them, ticked on the wall clock.

Its life follows ros2_control's hardware interface: the constructor reads the hardware
file and builds the drivers (no I/O); `start()` opens every device and runs the start-up
checks (servos ping with the right model, the boards answer, the arm is in remote control
and not protectively stopped, both cameras deliver frames of the calibrated size), and
only then turns torque on with every first target where the motors already are; any
failed check closes what was opened and raises StartupError before anything has moved.
Faults while running surface as DriverFault from the drivers or `check_faults()`, and the
runner's safe stop follows.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from trrg_bt.drivers.hardware.config import HardwareSettings, load_hardware
from trrg_bt.drivers.hardware.hand import HardwareHand
from trrg_bt.drivers.hardware.mjpeg_camera import MJPEGCamera
from trrg_bt.drivers.hardware.plugin import HARDWARE_DOC
from trrg_bt.drivers.hardware.ur_arm import URArm
from trrg_bt.errors import StartupError, UsageError
from trrg_bt.hal.backend import Backend, BackendOptions
from trrg_bt.hal.clock import WallClock
from trrg_bt.hal.devices import Devices
from trrg_bt.hand_model.limits import FINGERS


class HardwareBackend(Backend):
    """The devices of one lab's hand, from its hardware file (`--hardware FILE`)."""

    name = "hardware"
    doc = HARDWARE_DOC
    realtime = True
    tactile_sensor = "tactile"
    self_calibrating = False  # the real hand's calibration needs a person (docs/hardware.md)
    uses_scenes = False  # the real world is what it is

    def __init__(self, options: BackendOptions):
        super().__init__(options)
        if options.hardware_file is None:
            raise UsageError(
                "the hardware backend needs the hand's hardware file: --hardware FILE"
                " (docs/hardware.md; `trrg-emulate` prints one for a dry run)"
            )
        self.settings: HardwareSettings = load_hardware(options.hardware_file)
        settings = self.settings
        self.tick_budget_s = settings.pacing.tick_budget_s
        self.overruns_to_stop = settings.pacing.overruns_to_stop
        self.clock = WallClock()
        self.hand = HardwareHand.from_settings(settings, self.clock)
        self.servo_bus = self.hand.bus
        self.motor_boards = self.hand.boards
        self.arm = URArm.from_settings(
            settings.arm, servo_period_s=1.0 / options.rate_hz, clock=self.clock
        )
        cameras = settings.cameras
        self.cameras = {
            finger: MJPEGCamera(
                finger,
                getattr(cameras, finger).url,
                self.clock.now_s,
                image_size_px=(cameras.width_px, cameras.height_px),
                stall_timeout_s=cameras.stall_s,
            )
            for finger in FINGERS
        }
        self._devices = Devices(self.clock, self.hand, self.arm, dict(self.cameras))
        self.started = False
        self._opened: list[Callable[[], None]] = []  # closers, in opening order

    @property
    def devices(self) -> Devices:
        return self._devices

    def sensor_id(self, finger: str) -> str:
        """The camera's stream names the physical sensor its calibration belongs to."""
        return getattr(self.settings.cameras, finger).url

    def calibration_root(self) -> Path:
        """The hardware file's `calibration.dir`."""
        return self.settings.calibration_dir

    def start(self) -> None:
        """Open and check every device, then activate them; StartupError if any check fails."""
        if self.started:
            return
        try:
            self._open(self.servo_bus.open, self.servo_bus.close, self.servo_bus.check)
            for board in self.motor_boards.values():
                self._open(board.open, board.close, board.check)
            self._open(self.arm.open, self.arm.close, self.arm.check)
            # The run's time starts here, not with the slow connections before: the cameras
            # put their frames' capture times on it from their first frame on.
            self.clock.reset()
            for camera in self.cameras.values():
                self._open(camera.open, camera.close, camera.check)
            self.hand.activate()
        except StartupError:
            self.close()
            raise
        self.started = True

    def start_cameras(self) -> None:
        """Open and check the tactile cameras only (StartupError if one fails): calibrating
        a camera needs nothing else of the hand powered or connected."""
        if self.started:
            return
        try:
            for camera in self.cameras.values():
                self._open(camera.open, camera.close, camera.check)
        except StartupError:
            self.close()
            raise

    def step(self, dt_s: float) -> None:
        """Nothing: the real world moves on by itself (the runner paces the ticks)."""

    def check_faults(self) -> None:
        for camera in self.cameras.values():
            camera.check_faults()

    def close(self) -> None:
        """Disconnect everything opened, last opened first; the servos keep their torque, so
        the grip the safe stop left is held."""
        problems = []
        while self._opened:
            closer = self._opened.pop()
            try:
                closer()
            except Exception as error:  # close the rest whatever one does
                problems.append(f"{type(error).__name__}: {error}")
        self.started = False
        if problems:
            raise RuntimeError("; ".join(problems))

    def _open(
        self, opener: Callable[[], None], closer: Callable[[], None], check: Callable[[], object]
    ) -> None:
        opener()
        self._opened.append(closer)
        check()
