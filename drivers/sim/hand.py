"""The HAL `Hand` over the simulator: reads the motor-side joint states, latches commands.

What the hand reports is what its encoders measure: the base servo's position and
current (as force), the pivot angle, and the roller motor's angle through the gearbox,
which differs from the true roller angle by the backlash (see truth.py for the truth). On
an imperfect hand (config.py, a build's errors) each reading is off as its sensor would be:
the base joint and the pivot by their zero errors, the roller by its motion scale.
"""

from __future__ import annotations

import mujoco

from trrg_bt.drivers.command_log import CommandLog
from trrg_bt.drivers.sim.physics.drives import HandDrives
from trrg_bt.drivers.sim.physics.model import CompiledScene
from trrg_bt.hal.clock import Clock
from trrg_bt.hal.hand import FingerState, Hand, HandCommand, HandState
from trrg_bt.hand_model.limits import FINGERS


class SimHand(Hand):
    """Commands take effect from the next physics step, like a real bus write."""

    def __init__(
        self,
        scene: CompiledScene,
        data: mujoco.MjData,
        drives: HandDrives,
        clock: Clock,
        log: CommandLog,
    ):
        super().__init__()
        self._scene = scene
        self._data = data
        self._drives = drives
        self._clock = clock
        self._log = log

    def read_state(self) -> HandState:
        return HandState(self._clock.now_s(), {name: self.finger_state(name) for name in FINGERS})

    def finger_state(self, name: str) -> FingerState:
        """One finger as its encoders and the base servo's current measure it."""
        ids, data, drives = self._scene.fingers[name], self._data, self._drives
        scale = drives.roller_motion_scale(name)
        return FingerState(
            grip_position_m=float(data.qpos[ids.grip_qpos]) - drives.grip_zero_error_m(name),
            grip_force_n=-float(data.actuator_force[ids.grip_actuator]),  # closing is -x
            pivot_rad=float(data.qpos[ids.pivot_qpos]) - drives.pivot_zero_error_rad(name),
            roller_angle_rad=float(data.qpos[ids.motor_qpos]) / scale,
            roller_velocity_rad_s=float(data.qvel[ids.motor_dof]) / scale,
        )

    def write_command(self, command: HandCommand) -> None:
        self._log.record(self._clock.now_s(), "hand", "write_command", {"command": command})
        if sorted(command.fingers) != sorted(FINGERS):
            raise ValueError(f"a hand command needs fingers A and B, got {sorted(command.fingers)}")
        self._drives.command = command
