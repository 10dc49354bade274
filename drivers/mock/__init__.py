"""The mock backend: a deterministic in-memory hand and arm with scripted tactile signals.

Modules: `backend` (MockBackend), `hand` (HAL device), `world` (the physics), `deck`
(the card deck's peeling model), `config` (MockSceneConfig and its parts), `scenes`,
`tactile` (MockTactileSensor), `faults`, `truth` (ground truth), `plugin` (registration).
Shared with the simulator, in `trrg_bt.drivers`: `kinematic_arm` (the HAL arm) over
`tcp_motion`, `command_log`, `rate_limit`.

Every name below loads on first use: the plugin registers scenes by name alone, so that
loading plugins stays cheap.
"""

import importlib

_ON_FIRST_USE = {
    "CommandLog": "trrg_bt.drivers.command_log",
    "CommandRecord": "trrg_bt.drivers.command_log",
    **dict.fromkeys(
        (
            "CardDeckConfig",
            "HandLimits",
            "MockSceneConfig",
            "PenConfig",
            "ShearStep",
            "TactileConfig",
            "TactileScript",
        ),
        f"{__name__}.config",
    ),
    "FAULT_KINDS": f"{__name__}.faults",
    "Fault": f"{__name__}.faults",
    "MockBackend": f"{__name__}.backend",
    "MockTactileSensor": f"{__name__}.tactile",
    "DeckTruth": f"{__name__}.truth",
    "GroundTruth": f"{__name__}.truth",
    "PenTruth": f"{__name__}.truth",
}
__all__ = sorted(_ON_FIRST_USE)


def __getattr__(name: str):
    if name in _ON_FIRST_USE:
        return getattr(importlib.import_module(_ON_FIRST_USE[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
