"""Where each pixel of an unwarped tactile image is on the roller, from the image's shape
and the roller's surface alone (the layout `trrg_bt.sensors.unwarp` documents)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from trrg_bt.hand_model.roller_geometry import RollerGeometry

PATCH_HALF_ANGLE_RAD = math.pi / 4  # the sensing patch: |v| <= 45 deg


@dataclass(frozen=True)
class PatchGrid:
    """The unwarped patch: `cols` along u (the roller's -z end left), `rows` around it
    (+v at the top); pixel centres at u = -u_max + (j + 0.5) du, v = v_max - (i + 0.5) dv."""

    rows: int
    cols: int
    geometry: RollerGeometry = field(default_factory=RollerGeometry)
    patch_half_angle_rad: float = PATCH_HALF_ANGLE_RAD

    def __post_init__(self) -> None:
        if self.rows < 2 or self.cols < 2:
            raise ValueError(
                f"a patch grid needs at least 2 x 2 pixels, got {self.rows} x {self.cols}"
            )

    @classmethod
    def of(cls, image: np.ndarray, geometry: RollerGeometry | None = None) -> PatchGrid:
        return cls(int(image.shape[0]), int(image.shape[1]), geometry or RollerGeometry())

    @property
    def du_rad(self) -> float:
        return 2 * self.geometry.u_max / self.cols

    @property
    def dv_rad(self) -> float:
        """Roller angle per row: a roller turned by dv moves its surface one row down."""
        return 2 * self.patch_half_angle_rad / self.rows

    @property
    def px_per_mm_u(self) -> float:
        return 1.0 / (self.du_rad * self.geometry.r0_m * 1000.0)

    @property
    def px_per_mm_v(self) -> float:
        return 1.0 / (self.dv_rad * self.geometry.mid_radius_m * 1000.0)

    def pixel_to_uv(self, col, row) -> tuple[np.ndarray, np.ndarray]:
        u = -self.geometry.u_max + (np.asarray(col, float) + 0.5) * self.du_rad
        v = self.patch_half_angle_rad - (np.asarray(row, float) + 0.5) * self.dv_rad
        return u, v

    def band_rows(self, half_width_mm: float) -> tuple[int, int]:
        """The rows [first, last) within `half_width_mm` of the contact line (v = 0)."""
        half_rows = half_width_mm * self.px_per_mm_v
        middle = self.rows / 2
        first = max(0, math.floor(middle - half_rows))
        return first, min(self.rows, math.ceil(middle + half_rows))

    def uv_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """u and v of every pixel, rows x cols each."""
        cols, rows = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return self.pixel_to_uv(cols, rows)
