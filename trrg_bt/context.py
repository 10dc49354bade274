"""What a behaviour can reach during a run: the device handles, the blackboard, controllers.

Deliberately nothing else: no backend and no driver object (see handles.py), so no
simulator ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from trrg_bt.blackboard import Blackboard
from trrg_bt.hal import Arm, Clock, HandBuffer


@dataclass
class RunContext:
    hand: HandBuffer
    arm: Arm
    clock: Clock
    blackboard: Blackboard
    rate_hz: float
    controllers: dict[str, Any] = field(default_factory=dict)
