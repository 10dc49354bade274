"""What a behaviour can reach during a run: the HAL devices, the blackboard, controllers.

Deliberately nothing else: no backend object, so no simulator ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from trrg_bt.blackboard import Blackboard
from trrg_bt.hal import Arm, Clock, Devices, Hand


@dataclass
class RunContext:
    devices: Devices
    blackboard: Blackboard
    rate_hz: float
    controllers: dict[str, Any] = field(default_factory=dict)

    @property
    def hand(self) -> Hand:
        return self.devices.hand

    @property
    def arm(self) -> Arm:
        return self.devices.arm

    @property
    def clock(self) -> Clock:
        return self.devices.clock
