"""The hand as behaviours and drivers see it: each finger's state and command, in SI units.

Behaviours command the hand through `Finger` handles on a `HandBuffer`; the runner reads
the hand once and writes it once per tick, so a tick sees one consistent state and sends
one consistent command.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

from trrg_bt.hand_model.limits import (
    FINGERS,
    GRIP_PAST_MIDPLANE_M,
    MAX_GRIP_FORCE_N,
    MAX_GRIP_POSITION_M,
    PIVOT_LIMIT_RAD,
)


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
        _check_range("grip position_m", position_m, -GRIP_PAST_MIDPLANE_M, MAX_GRIP_POSITION_M)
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

    What behaviours hold (trrg_bt/tree/context.py): it reaches no driver, so no backend.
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


class Hand(ABC):
    """The two-finger hand's driver: `read_state` and `write_command`, once per tick each.

    The reading and the command being built live in `buffer`, the one `HandBuffer` that
    behaviours are handed too (it points to no driver), so nothing is copied between them.
    Scripts without a tree command the hand through the same handles: `hand.A`, `hand.B`.
    """

    def __init__(self) -> None:
        self.buffer = HandBuffer()
        self._started = False

    @property
    def state(self) -> HandState:
        return self.buffer.state

    @property
    def pending(self) -> HandCommand:
        return self.buffer.pending

    @pending.setter
    def pending(self, command: HandCommand) -> None:
        self.buffer.pending = command

    @property
    def fingers(self) -> dict[str, Finger]:
        return self.buffer.fingers

    @property
    def A(self) -> Finger:  # noqa: N802 - the paper names the fingers A and B
        return self.buffer.A

    @property
    def B(self) -> Finger:  # noqa: N802
        return self.buffer.B

    def finger(self, name: str) -> Finger:
        return self.buffer.finger(name)

    def read(self) -> HandState:
        """Read the hand once (the runner calls this at the start of every tick); the
        first reading makes the pending command hold the hand where it is."""
        self.buffer.state = self.read_state()
        if not self._started:
            self.buffer.pending = hold_command(self.buffer.state, self.buffer.pending)
            self._started = True
        return self.buffer.state

    def write(self) -> None:
        """Send the tick's command once (the runner calls this at the end of every tick)."""
        self.write_command(self.buffer.pending)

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


def _check_finite(what: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value}")


def _check_range(what: str, value: float, low: float, high: float) -> None:
    _check_finite(what, value)
    if not low - 1e-9 <= value <= high + 1e-9:
        raise ValueError(f"{what} = {value:g} is outside [{low:g}, {high:g}]")
