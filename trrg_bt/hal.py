"""Hardware abstraction: the arm, the hand and its two fingers, tactile cameras, a clock.

Everything is in SI units. Behaviours command the hand through `Finger` handles; the
runner reads the hand once and writes it once per tick, so a tick sees one consistent
state and sends one consistent command.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace

import numpy as np

FINGERS = ("A", "B")
PIVOT_LIMIT_RAD = math.pi / 2
MAX_GRIP_FORCE_N = 68.3
MAX_GRIP_POSITION_M = 0.080  # each roller up to 80 mm from the hand's mid-plane (160 mm opening)
MAX_ROLLER_SPEED_RAD_S = 10.0  # about 95 rpm, 0.2 m/s at the 20 mm roller surface

# UR5e limits for the TCP with the hand attached (kept below the controller's maxima).
MAX_TCP_SPEED_M_S = 1.0
MAX_TCP_ACCEL_M_S2 = 5.0
MAX_TCP_ROTATION_SPEED_RAD_S = math.pi  # the wrist joints turn at up to 180 deg/s


@dataclass(frozen=True)
class Pose:
    """A TCP pose: position and rotation vector (axis * angle), as the UR controller uses."""

    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def as_list(self) -> list[float]:
        return [*self.position_m, *self.rotation_rad]

    @classmethod
    def from_list(cls, values: list[float] | tuple[float, ...]) -> Pose:
        if len(values) != 6:
            raise ValueError(f"a pose has 6 numbers (x y z rx ry rz), got {len(values)}")
        v = [float(x) for x in values]
        return cls((v[0], v[1], v[2]), (v[3], v[4], v[5]))


@dataclass(frozen=True)
class FingerState:
    """One finger as measured: base joint, pivot and roller (a positive roller angle turns
    it about its stator's +z, moving the contacted surface towards -v)."""

    grip_position_m: float = MAX_GRIP_POSITION_M  # roller surface to the hand's mid-plane
    grip_force_n: float = 0.0  # normal force the base joint exerts
    pivot_rad: float = 0.0
    roller_angle_rad: float = 0.0
    roller_velocity_rad_s: float = 0.0


@dataclass(frozen=True)
class FingerCommand:
    """What one finger is told to do; latched until changed.

    The roller runs in velocity mode unless `roller_angle_rad` is set (position mode).
    """

    grip_position_m: float = MAX_GRIP_POSITION_M
    grip_force_limit_n: float = 10.0
    pivot_rad: float = 0.0
    roller_velocity_rad_s: float = 0.0
    roller_angle_rad: float | None = None


@dataclass(frozen=True)
class HandState:
    stamp_s: float
    fingers: dict[str, FingerState]


@dataclass(frozen=True)
class HandCommand:
    fingers: dict[str, FingerCommand]


class Finger:
    """A behaviour's handle on one finger: the latest state and a buffered command."""

    def __init__(self, name: str, hand: HandBuffer):
        self.name = name
        self._hand = hand

    @property
    def state(self) -> FingerState:
        return self._hand.state.fingers[self.name]

    @property
    def command(self) -> FingerCommand:
        return self._hand.pending.fingers[self.name]

    def command_grip(self, position_m: float, force_limit_n: float) -> None:
        """Move the base joint towards `position_m`, never pushing harder than the limit."""
        _check_range("grip position_m", position_m, 0.0, MAX_GRIP_POSITION_M)
        _check_range("grip force_limit_n", force_limit_n, 0.0, MAX_GRIP_FORCE_N)
        self._update(grip_position_m=position_m, grip_force_limit_n=force_limit_n)

    def command_pivot(self, angle_rad: float) -> None:
        _check_range("pivot angle_rad", angle_rad, -PIVOT_LIMIT_RAD, PIVOT_LIMIT_RAD)
        self._update(pivot_rad=angle_rad)

    def command_roller_velocity(self, velocity_rad_s: float) -> None:
        _check_finite("roller velocity_rad_s", velocity_rad_s)
        self._update(roller_velocity_rad_s=velocity_rad_s, roller_angle_rad=None)

    def command_roller_angle(self, angle_rad: float) -> None:
        _check_finite("roller angle_rad", angle_rad)
        self._update(roller_velocity_rad_s=0.0, roller_angle_rad=angle_rad)

    def _update(self, **changes: float | None) -> None:
        pending = self._hand.pending
        fingers = dict(pending.fingers)
        fingers[self.name] = replace(fingers[self.name], **changes)
        self._hand.pending = HandCommand(fingers)


class HandBuffer:
    """A hand's latest state and the command being built for it, behind `Finger` handles.

    What behaviours hold (see handles.py): it reaches no driver, so no backend.
    """

    def __init__(self) -> None:
        self.fingers = {name: Finger(name, self) for name in FINGERS}
        self.state: HandState = HandState(0.0, {n: FingerState() for n in FINGERS})
        self.pending: HandCommand = HandCommand({n: FingerCommand() for n in FINGERS})

    @property
    def A(self) -> Finger:  # noqa: N802 - the paper names the fingers A and B
        return self.fingers["A"]

    @property
    def B(self) -> Finger:  # noqa: N802
        return self.fingers["B"]

    def finger(self, name: str) -> Finger:
        try:
            return self.fingers[name]
        except KeyError:
            raise ValueError(f"no finger '{name}': the fingers are A and B") from None


class Hand(HandBuffer, ABC):
    """The two-finger hand. Drivers implement `read_state` and `write_command`."""

    def __init__(self) -> None:
        super().__init__()
        self._started = False

    def read(self) -> HandState:
        """Read the hand once (the runner calls this at the start of every tick)."""
        self.state = self.read_state()
        if not self._started:
            self.pending = hold_command(self.state, self.pending)
            self._started = True
        return self.state

    def write(self) -> None:
        """Send the tick's command once (the runner calls this at the end of every tick)."""
        self.write_command(self.pending)

    @abstractmethod
    def read_state(self) -> HandState: ...

    @abstractmethod
    def write_command(self, command: HandCommand) -> None: ...


def hold_command(state: HandState, previous: HandCommand) -> HandCommand:
    """A command that keeps every finger where it is: rollers stopped, grip held."""
    return HandCommand(
        {
            name: FingerCommand(
                grip_position_m=finger.grip_position_m,
                grip_force_limit_n=previous.fingers[name].grip_force_limit_n,
                pivot_rad=finger.pivot_rad,
                roller_velocity_rad_s=0.0,
                roller_angle_rad=None,
            )
            for name, finger in state.fingers.items()
        }
    )


@dataclass(frozen=True)
class ArmState:
    stamp_s: float
    tcp_pose: Pose
    tcp_speed: tuple[float, ...] = (0.0,) * 6  # m/s and rad/s, base frame
    moving: bool = False
    protective_stop: bool = False


class Arm(ABC):
    """The UR5e arm carrying the hand; commands return at once, motion runs on."""

    @abstractmethod
    def read(self) -> ArmState: ...

    @abstractmethod
    def move_linear(self, pose: Pose, speed_m_s: float, accel_m_s2: float) -> None:
        """Start a straight-line TCP move to `pose`."""

    @abstractmethod
    def speed_linear(self, twist: tuple[float, ...], accel_m_s2: float) -> None:
        """Move the TCP at a constant twist (vx vy vz m/s, wx wy wz rad/s)."""

    @abstractmethod
    def servo_pose(self, pose: Pose) -> None:
        """Track `pose` from tick to tick (for streamed targets)."""

    @abstractmethod
    def rotate_wrist(self, angle_rad: float, speed_rad_s: float) -> None:
        """Turn the last wrist joint by `angle_rad` relative to where it is."""

    @abstractmethod
    def stop(self, decel_m_s2: float = 2.0) -> None:
        """Decelerate to a standstill."""


@dataclass(frozen=True)
class CameraFrame:
    """One raw image from a tactile camera, stamped when it was captured."""

    image: np.ndarray  # H x W x 3, uint8, RGB
    capture_time_s: float
    sequence: int


class TactileCamera(ABC):
    """The camera inside one roller; `latest` never blocks (latest-frame semantics)."""

    finger: str

    @abstractmethod
    def latest(self) -> CameraFrame | None: ...


class Clock(ABC):
    @abstractmethod
    def now_s(self) -> float: ...


@dataclass
class Devices:
    """The HAL objects one backend provides to a run."""

    clock: Clock
    hand: Hand
    arm: Arm
    cameras: dict[str, TactileCamera] = field(default_factory=dict)


def _check_finite(what: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value}")


def _check_range(what: str, value: float, low: float, high: float) -> None:
    _check_finite(what, value)
    if not low - 1e-9 <= value <= high + 1e-9:
        raise ValueError(f"{what} = {value:g} is outside [{low:g}, {high:g}]")
