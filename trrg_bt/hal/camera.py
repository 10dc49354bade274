"""The camera inside each roller: raw frames, stamped at capture, latest frame only."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from trrg_bt.lazy_import import lazy_module

np = lazy_module("numpy")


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
