"""The HAL `Hand` over the real hand's drivers: both base servos on one Dynamixel bus and
each finger's motor board, with the linkages turning motor angles, currents and speeds
into the HAL's grip positions, grip forces, pivot angles and roller speeds.

A tick reads the servos once (one sync read) and writes them once (one sync write); each
board gets one exchange, in `write_command`, whose reply is the board's part of the next
tick's reading (a tick old, as a camera frame is).

A write reaches every device even when one of them fails, so the safe stop that follows a
fault still stops the other board's roller; the failure is raised once all have been
tried. A board that has failed (or whose exchange was cut short, by Ctrl-C) is from then
on only told to hold (`MotorBoard.stop()`: the line resynchronised, its flags not judged
again, as they were reported already) until `activate()`.
"""

from __future__ import annotations

import math
import termios
from collections.abc import Mapping

from trrg_bt.drivers.hardware.config import BaseJointSettings, HardwareSettings
from trrg_bt.drivers.hardware.motor_board import FingerMotorState, FingerMotorTargets, MotorBoard
from trrg_bt.drivers.hardware.servo_bus import BaseJointBus, BaseJointGoal
from trrg_bt.errors import DriverFault
from trrg_bt.hal.hand import FingerState, Hand, HandCommand, HandState
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.linkages import BaseLinkage, PivotLinkage, RollerGearTrain


class HardwareHand(Hand):
    """Both fingers of the real TRRG behind the HAL."""

    def __init__(
        self,
        bus: BaseJointBus,
        boards: Mapping[str, MotorBoard],
        joints: Mapping[str, BaseJointSettings],
        linkage: BaseLinkage,
        pivot: PivotLinkage,
        gears: RollerGearTrain,
        clock,
    ):
        super().__init__()
        self.bus = bus
        self.boards = dict(boards)
        self.joints = dict(joints)
        self.linkage = linkage
        self.pivot = pivot
        self.gears = gears
        self.clock = clock
        self._board_states: dict[str, FingerMotorState] = {}
        self._link_angles_rad = {f: 0.0 for f in FINGERS}
        self._failed_boards: set[str] = set()  # only told to hold until activate()

    @classmethod
    def from_settings(cls, settings: HardwareSettings, clock) -> HardwareHand:
        """The hand as the hardware file describes it: its servo bus, both motor boards and
        the linkages, built but not opened."""
        bus = settings.servo_bus
        servo_bus = BaseJointBus(
            bus.port,
            bus.baud_rate,
            {"A": bus.servo_id_A, "B": bus.servo_id_B},
            current_limit_a=bus.current_limit_a,
            timeout_s=bus.timeout_s,
        )
        boards = settings.motor_boards
        motor_boards = {
            finger: MotorBoard(
                finger,
                getattr(boards, finger).url,
                getattr(boards, finger).board_id,
                baud_rate=boards.baud_rate,
                watchdog_s=boards.watchdog_s,
                timeout_s=boards.timeout_s,
            )
            for finger in FINGERS
        }
        joints = settings.base_joints
        return cls(
            servo_bus,
            motor_boards,
            {finger: getattr(joints, finger) for finger in FINGERS},
            BaseLinkage(joints.input_link_m, joints.closed_position_m),
            PivotLinkage(boards.pivot_ratio),
            RollerGearTrain(boards.roller_gear_ratio),
            clock,
        )

    def activate(self) -> None:
        """Torque on and modes set, every first target where the motors are (no jump)."""
        self.bus.activate()
        self._failed_boards.clear()
        for finger, board in self.boards.items():
            self._board_states[finger] = board.activate()

    def read_state(self) -> HandState:
        servos = self.bus.read()
        fingers = {}
        for finger in FINGERS:
            servo = servos[finger]
            link_rad = self._link_angle_rad(finger, servo.position_rad)
            self._link_angles_rad[finger] = link_rad
            motors = self._board_states[finger]
            fingers[finger] = FingerState(
                grip_position_m=self.linkage.position_m(link_rad),
                grip_force_n=self._grip_force_n(finger, servo.current_a, link_rad),
                pivot_rad=self.pivot.pivot_rad(motors.pivot.position_rad),
                roller_angle_rad=self.gears.roller_rad(motors.roller.position_rad),
                roller_velocity_rad_s=self.gears.roller_rad(motors.roller.velocity_rad_s),
            )
        return HandState(self.clock.now_s(), fingers)

    def write_command(self, command: HandCommand) -> None:
        """Each board its targets, then the servos their goals. Every device is tried
        whatever DriverFault another raises; the first (with any others) is raised after."""
        goals, targets = {}, {}
        for finger, wanted in command.fingers.items():
            joint = self.joints[finger]
            link_rad = self.linkage.goal_link_angle_rad(wanted.grip_position_m)
            current_a = self.linkage.current_a(
                wanted.grip_force_limit_n, self._link_angles_rad[finger]
            )
            goals[finger] = BaseJointGoal(
                joint.closed_rad + joint.opening_sign * link_rad, abs(current_a)
            )
            roller_rad = wanted.roller_angle_rad
            targets[finger] = FingerMotorTargets(
                pivot_motor_rad=self.pivot.motor_rad(wanted.pivot_rad),
                roller_motor_rad_s=self.gears.motor_rad(wanted.roller_velocity_rad_s),
                roller_motor_rad=None if roller_rad is None else self.gears.motor_rad(roller_rad),
            )
        failures: list[Exception] = []
        for finger, finger_targets in targets.items():
            try:
                self._board_states[finger] = self._command_board(finger, finger_targets)
            except DriverFault as fault:
                failures.append(fault)
        try:
            self.bus.write(goals)
        except DriverFault as fault:
            failures.append(fault)
        if failures:
            if len(failures) == 1:
                raise failures[0]
            raise DriverFault("; ".join(str(f) for f in failures)) from failures[0]

    def _command_board(self, finger: str, targets: FingerMotorTargets) -> FingerMotorState:
        board = self.boards[finger]
        try:
            if finger in self._failed_boards:
                return board.stop()
            return board.exchange(targets)
        except (OSError, termios.error) as error:  # the port itself, e.g. a vanished pty's
            self._failed_boards.add(finger)  # tcflush: name the board it belongs to
            kind = f"{type(error).__module__}.{type(error).__name__}".removeprefix("builtins.")
            raise DriverFault(
                f"{board.name}: its port failed ({kind}: {error}): the board was unplugged or"
                " lost power"
            ) from error
        except BaseException:  # a fault, or Ctrl-C mid-exchange: a reply may be on its way
            self._failed_boards.add(finger)
            raise

    def _link_angle_rad(self, finger: str, servo_rad: float) -> float:
        joint = self.joints[finger]
        return min(
            max(joint.opening_sign * (servo_rad - joint.closed_rad), 0.0),
            self.linkage.max_link_angle_rad,
        )

    def _grip_force_n(self, finger: str, current_a: float, link_rad: float) -> float:
        """The normal force the servo presses with: its current towards closing."""
        closing_a = -self.joints[finger].opening_sign * current_a
        if closing_a <= 0 or link_rad >= self.linkage.max_link_angle_rad - 1e-6:
            return 0.0
        force_n = self.linkage.force_from_current_n(closing_a, link_rad)
        return force_n if math.isfinite(force_n) else 0.0
