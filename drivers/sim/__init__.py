"""The MuJoCo backend: the TRRG hand (rolling, pivoting, current-limited fingers) on a UR5e.

`backend` (SimBackend), `config` (SimSceneConfig and its parts), `scenes`, `hand` and
`arm` (HAL devices), `harness` (scripted use without a tree), `plugin` (registration);
`physics/` (the MJCF model, objects, drives, ground truth), `tactile/` (the simulated
tactile cameras), `scorers/` (task scorers). Shared with the mock, in `trrg_bt.drivers`:
`kinematic_arm` over `tcp_motion`, `command_log`, `rate_limit`.

Every name below loads on first use: the plugin registers scenes by name alone, so that
commands that only read trees import neither the configs nor MuJoCo.
"""

import importlib

_ON_FIRST_USE = {
    **dict.fromkeys(
        (
            "CableConfig",
            "CalibBallConfig",
            "CameraTiming",
            "CardDeckConfig",
            "ContactParams",
            "CreditCardConfig",
            "CupTurntableConfig",
            "EllipseConfig",
            "HandParams",
            "IrregularConfig",
            "PenConfig",
            "PrismConfig",
            "SimSceneConfig",
            "SphereConfig",
            "TableConfig",
        ),
        "config",
    ),
    "SimBackend": "backend",
}
__all__ = sorted(_ON_FIRST_USE)


def __getattr__(name: str):
    if name in _ON_FIRST_USE:
        return getattr(importlib.import_module(f"{__name__}.{_ON_FIRST_USE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
