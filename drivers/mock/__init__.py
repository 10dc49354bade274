"""The mock backend: a deterministic in-memory hand and arm with scripted tactile signals.

Modules: `backend` (MockBackend), `hand`, `arm` (HAL devices), `world` (the physics),
`config` (MockSceneConfig and its parts), `scenes`, `tactile` (MockTactileSensor),
`faults`, `truth` (ground truth), `command_log`, `kinematics`, `plugin` (registration).
"""

from trrg_bt.drivers.command_log import CommandLog, CommandRecord

from .backend import MockBackend
from .config import (
    CardDeckConfig,
    HandLimits,
    MockSceneConfig,
    PenConfig,
    ShearStep,
    TactileConfig,
    TactileScript,
)
from .faults import FAULT_KINDS, Fault
from .tactile import MockTactileSensor
from .truth import DeckTruth, GroundTruth, PenTruth

__all__ = [
    "FAULT_KINDS",
    "CardDeckConfig",
    "CommandLog",
    "CommandRecord",
    "DeckTruth",
    "Fault",
    "GroundTruth",
    "HandLimits",
    "MockBackend",
    "MockSceneConfig",
    "MockTactileSensor",
    "PenConfig",
    "PenTruth",
    "ShearStep",
    "TactileConfig",
    "TactileScript",
]
