"""Backends provide the HAL devices for a run: the mock, the simulator or the hardware."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from trrg_bt.hal.devices import Devices

if TYPE_CHECKING:
    from trrg_bt.hal.scene_view import SceneView


@dataclass(frozen=True)
class BackendOptions:
    """What the runner tells a backend when it is created."""

    seed: int = 0
    scene: str | None = None
    scene_config: Any = None  # built by the scene for this backend, from the seed
    rate_hz: float = 100.0
    hardware_file: Path | None = None  # the devices of a real hand (--hardware)


class Backend(ABC):
    """One run's connection to a world, real or simulated.

    Simulated backends advance only in `step`, in lockstep with the tick, which makes
    a run with a given seed repeatable; a real-time backend's `step` does nothing and
    the runner paces ticks by the wall clock.
    """

    name: ClassVar[str]
    doc: ClassVar[str] = ""
    realtime: ClassVar[bool] = False
    tactile_sensor: ClassVar[str | None] = None  # sensor type that reads this backend
    self_calibrating: ClassVar[bool] = False  # may run the tactile calibration itself
    default_scene: ClassVar[str | None] = None
    uses_scenes: ClassVar[bool] = True  # False: the real world, whatever a tree's `scene:` says
    # Real-time pacing (runtime/pacing.py): a tick's work may take this long (None: the
    # tick period), and this many overruns in a row are a fault (None: never).
    tick_budget_s: float | None = None
    overruns_to_stop: int | None = None

    def __init__(self, options: BackendOptions):
        self.options = options

    @property
    @abstractmethod
    def devices(self) -> Devices: ...

    def start(self) -> None:  # noqa: B027 - optional hook
        """Connect or load; called once before the first tick."""

    def start_cameras(self) -> None:
        """Start only what the tactile cameras need, for a camera calibration on the bench
        (the camera and its mirror before the roller is assembled); by default everything."""
        self.start()

    @abstractmethod
    def step(self, dt_s: float) -> None:
        """Advance the world by `dt_s` (simulated) or do nothing (real time)."""

    def check_faults(self) -> None:  # noqa: B027 - optional hook
        """Raise `DriverFault` if a device has failed since the last check."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Disconnect; called once, after the safe stop."""

    def use_tactile_cameras(self) -> None:  # noqa: B027 - optional hook
        """Called by a tactile sensor before it reads frames: backends whose cameras cost
        nothing until asked for (the simulator's) turn them on here."""

    def sensor_id(self, finger: str) -> str:
        """Names `finger`'s physical tactile sensor, so that calibration files made for one
        sensor are never applied to another."""
        return "default"

    def scene_view(self) -> SceneView | None:
        """The world in 3-D for a replay (`hal/scene_view.py`); None where it is not known
        (the real world)."""
        return None

    def calibration_root(self) -> Path | None:
        """The folder this backend's sensors keep their calibration under (None: the
        default, `$TRRG_BT_CALIBRATION_DIR` or the cache)."""
        return None
