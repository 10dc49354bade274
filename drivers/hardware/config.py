"""The hardware file: where every device of a lab's hand, arm and cameras is and the limits
the backend keeps, declared once so the same declaration validates the file (positions,
units, ranges, did-you-mean) and gives its JSON Schema for editors
(`python -m trrg_bt.drivers.hardware.config > hardware.schema.json`).

    version: 1
    servo_bus: {port: /dev/ttyUSB0, baud_rate: 1000000, servo_id_A: 1, servo_id_B: 2}
    motor_boards:
      A: {url: /dev/ttyACM0, board_id: 1}
      B: {url: /dev/ttyACM1, board_id: 2}
    arm: {host: 192.168.1.10}
    cameras:
      A: {url: "http://192.168.1.21:8080/?action=stream"}
      B: {url: "http://192.168.1.22:8080/?action=stream"}
    calibration: {dir: ~/trrg-calibration}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from trrg_bt.tree.params import param
from trrg_bt.tree.settings_file import load_settings, settings_schema

FORMAT_VERSION = 1
DYNAMIXEL_BAUD_RATES = (57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)


@dataclass(frozen=True)
class ServoBusSettings:
    """The base joints' Dynamixel bus: one USB adapter, both fingers' XM430-W350 servos."""

    port: str = param("serial port of the bus's USB adapter, e.g. /dev/ttyUSB0")
    baud_rate: int = param(
        "baud rate the servos are set to", 1_000_000, choices=DYNAMIXEL_BAUD_RATES
    )
    servo_id_A: int = param("Dynamixel ID of finger A's base servo", 1, range=(0, 252))
    servo_id_B: int = param("Dynamixel ID of finger B's base servo", 2, range=(0, 252))
    current_limit_a: float = param(
        "the servos' current limit (EEPROM), above any grip's goal current", 2.3, range=(0.0, 3.2)
    )
    timeout_s: float = param(
        "how long a reply may take before the bus has failed", 0.02, range=(0.001, 1.0)
    )

    def __post_init__(self) -> None:
        if self.servo_id_A == self.servo_id_B:
            raise ValueError(f"servo_id_A and servo_id_B are both {self.servo_id_A}")


@dataclass(frozen=True)
class BaseJointSettings:
    """Where one finger's base servo stands at full close and which way it opens."""

    closed_rad: float = param(
        "the servo's angle with the finger fully closed (its roller on the mid-plane)", 3.1416
    )
    opening_sign: int = param(
        "+1 if the servo's angle grows as the finger opens, else -1", 1, choices=(1, -1)
    )


@dataclass(frozen=True)
class BaseJointsSettings:
    """The base joints' four-bar linkage as measured on this hand (trrg_bt.hand_model.linkages)."""

    A: BaseJointSettings = field(default_factory=BaseJointSettings)
    B: BaseJointSettings = field(default_factory=lambda: BaseJointSettings(opening_sign=-1))
    input_link_m: float = param(
        "the four-bar's input link (Table 1's L2)", 0.060, range=(0.01, 0.3)
    )
    closed_position_m: float = param(
        "roller surface to the mid-plane at full close", 0.0, range=(0.0, 0.08)
    )


@dataclass(frozen=True)
class MotorBoardSettings:
    """One finger's motor board, driving its pivot and roller motors."""

    url: str = param("serial port or URL of the board: /dev/ttyACM0, socket://host:port")
    board_id: int = param("the id the board answers a ping with", range=(0, 255))


@dataclass(frozen=True)
class MotorBoardsSettings:
    """Both fingers' motor boards and what they share."""

    A: MotorBoardSettings
    B: MotorBoardSettings
    baud_rate: int = param("the boards' serial baud rate", 1_000_000, range=(9_600, 12_000_000))
    watchdog_s: float = param(
        "the boards stop their motors when no command has come for this long",
        0.1,
        range=(0.02, 1.0),
    )
    timeout_s: float = param(
        "how long a reply may take before the board has failed", 0.02, range=(0.001, 1.0)
    )
    roller_gear_ratio: float = param(
        "roller motor turns per roller turn (paper: 331)", 331.0, range=(1.0, 10_000.0)
    )
    pivot_ratio: float = param(
        "pivot turns per pivot-motor output turn (the five-bar: 1)", 1.0, range=(0.01, 100.0)
    )


@dataclass(frozen=True)
class ArmSettings:
    """The UR5e's controller."""

    host: str = param("the controller's IP address or host name")
    rtde_frequency_hz: float = param("RTDE data rate (500 on e-Series)", 500.0, range=(1.0, 500.0))
    connect_timeout_s: float = param(
        "how long connecting may take before it has failed", 5.0, range=(0.1, 60.0)
    )
    watchdog_hz: float = param(
        "the RTDE watchdog: the controller stops the arm when the loop reads it less often",
        10.0,
        range=(1.0, 500.0),
    )


@dataclass(frozen=True)
class CameraSettings:
    """One roller's tactile camera, as mjpg_streamer serves it."""

    url: str = param("the MJPEG stream, e.g. http://192.168.1.21:8080/?action=stream")


@dataclass(frozen=True)
class CamerasSettings:
    """Both rollers' tactile cameras and what they share."""

    A: CameraSettings
    B: CameraSettings
    width_px: int = param("frame width the pipeline is calibrated for", 640, range=(16, 4096))
    height_px: int = param("frame height the pipeline is calibrated for", 480, range=(16, 4096))
    stall_s: float = param("no new frame for this long is a camera stall", 0.2, range=(0.05, 5.0))


@dataclass(frozen=True)
class CalibrationSettings:
    """Where this hand's tactile calibration files live."""

    dir: str = param(
        "folder of the tactile calibration: trrg-calibrate writes it there, runs read it",
        "~/.cache/trrg-bt/calibration",
    )


@dataclass(frozen=True)
class PacingSettings:
    """The real-time loop: ticks on the wall clock, and how much lateness is a fault."""

    tick_budget_s: float = param(
        "a tick taking longer than this counts as an overrun", 0.008, range=(0.001, 1.0)
    )
    overruns_to_stop: int = param(
        "this many overruns in a row end the run in the safe stop", 5, range=(1, 1000)
    )


@dataclass(frozen=True)
class HardwareSettings:
    """A lab's TRRG hand, UR5e and tactile cameras: ports, addresses, ids and limits."""

    version: int = param("the hardware file's format version", choices=(FORMAT_VERSION,))
    servo_bus: ServoBusSettings
    motor_boards: MotorBoardsSettings
    arm: ArmSettings
    cameras: CamerasSettings
    base_joints: BaseJointsSettings = field(default_factory=BaseJointsSettings)
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    pacing: PacingSettings = field(default_factory=PacingSettings)

    @property
    def calibration_dir(self) -> Path:
        return Path(self.calibration.dir).expanduser()


def load_hardware(path: str | Path) -> HardwareSettings:
    """The hardware file at `path`, validated (raises TreeErrors naming each problem)."""
    return load_settings(path, HardwareSettings)


def hardware_schema() -> dict:
    """The JSON Schema of hardware files, for editors."""
    return settings_schema(HardwareSettings, "trrg-bt hardware file")


if __name__ == "__main__":
    import json

    print(json.dumps(hardware_schema(), indent=2))
