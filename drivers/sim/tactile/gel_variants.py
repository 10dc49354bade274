"""Simulated sensors with other gels than this hand's: markers of another size, pitch or ink,
and a smaller camera, rendered unwarped through the optics' true maps, with where their
markers truly are. Marker detection must work on any gel from the geometry it measures at
calibration; these are the gels its tests and benchmark check it on."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from trrg_bt.drivers.sim.tactile.camera import GRID_SHAPE
from trrg_bt.drivers.sim.tactile.gel_image import GelAppearance, GelRenderer
from trrg_bt.drivers.sim.tactile.optics import LensModel, TactileOptics

ANGLE_RAD = 0.1  # the rotor's angle in every frame (the renderer's sense)
PRESS_M, PRESS_SIGMA_M = 0.0003, 0.003  # a broad press: peak depth, Gaussian width
SHEAR_M, SHEAR_SIGMA_M = 0.0005, 0.006  # the gel's peak drag along the roller, its width
_PATCH_LENGTH_MM = 27.0  # marker rows fit in this much of the roller's length


@dataclass(frozen=True)
class GelVariant:
    """A sensor's markers: diameter and pitch along the roller (mm), columns around it,
    ink albedo (the coating's is 0.8); the camera (this hand's 640 x 480, or the same lens
    at 320 x 240) and the unwarp scale."""

    diameter_mm: float = 0.7
    columns: int = 64
    pitch_u_mm: float = 2.0
    ink: float = 0.07
    small_camera: bool = False
    px_per_mm: float = 8.0


class GelVariantCamera:
    """Unwarped frames of one gel variant, and where its markers are in them."""

    def __init__(self, gel: GelVariant):
        lens = LensModel()
        if gel.small_camera:  # the same lens at half the resolution
            lens = dataclasses.replace(
                lens, width_px=320, height_px=240, fx_px=170.0, fy_px=170.0, cx_px=161.2,
                cy_px=118.45,
            )  # fmt: skip
        optics = TactileOptics(lens=lens)
        appearance = GelAppearance(
            marker_diameter_m=gel.diameter_mm / 1000,
            marker_columns=gel.columns,
            marker_pitch_u_m=gel.pitch_u_mm / 1000,
            marker_rows=int(_PATCH_LENGTH_MM / gel.pitch_u_mm),
            ink_albedo=gel.ink,
        )
        self.gel = gel
        self.renderer = GelRenderer(optics, appearance)
        self.map_x, self.map_y = optics.unwarp_maps(gel.px_per_mm)
        u, v = optics.patch_grid(*GRID_SHAPE)
        grid_u, grid_v = np.meshgrid(u, v, indexing="ij")
        self._du_m = optics.roller.r0_m * (grid_u - np.mean(optics.u_range_rad))
        self._dv_m = np.asarray(optics.roller.radius_at(grid_u)) * grid_v

    @property
    def visible_mask(self) -> np.ndarray:
        """Where the unwarped image shows the sensing patch."""
        return self.map_x >= 0

    def frame(self, seed: int, *, pressed: bool = False, sheared: bool = False) -> np.ndarray:
        """An unwarped frame: nothing in contact, the broad press, and/or its drag."""
        r2 = self._du_m**2 + self._dv_m**2
        depth = PRESS_M * np.exp(-r2 / (2 * PRESS_SIGMA_M**2)) if pressed else None
        shear = None
        if sheared:
            shear = np.zeros((*GRID_SHAPE, 2))
            shear[..., 0] = SHEAR_M * np.exp(-r2 / (2 * SHEAR_SIGMA_M**2))
            depth = np.zeros(GRID_SHAPE) if depth is None else depth
        raw = self.renderer.render(
            depth, shear, roller_angle_rad=ANGLE_RAD, rng=np.random.default_rng(seed)
        )
        return cv2.remap(raw, self.map_x, self.map_y, cv2.INTER_LINEAR)

    def true_centres(self, region: np.ndarray, *, interior: bool = True) -> np.ndarray:
        """The markers' centres (col, row) with nothing in contact, inside the image, and
        with `interior` only those a diameter or more inside `region` (where none is cut)."""
        optics, appearance = self.renderer.optics, self.renderer.appearance
        rows_px, cols_px = self.map_x.shape
        u0, u1 = optics.u_range_rad
        along_m = appearance.marker_first_row_m + appearance.marker_pitch_u_m * np.arange(
            appearance.marker_rows
        )
        u = u0 + along_m / optics.roller.r0_m
        v_rotor = (np.arange(appearance.marker_columns) + 0.5) * 2 * math.pi
        v = np.mod(v_rotor / appearance.marker_columns + ANGLE_RAD + math.pi, 2 * math.pi)
        v = v - math.pi
        col = (u - u0) / (u1 - u0) * cols_px - 0.5
        row = (optics.patch_half_angle_rad - v) / (2 * optics.patch_half_angle_rad) * rows_px
        cc, rr = np.meshgrid(col, row - 0.5)
        centres = np.column_stack([cc.ravel(), rr.ravel()])
        r, c = np.rint(centres[:, 1]).astype(int), np.rint(centres[:, 0]).astype(int)
        inside = (r >= 0) & (r < rows_px) & (c >= 0) & (c < cols_px)
        centres, r, c = centres[inside], r[inside], c[inside]
        if not interior:
            return centres
        margin = round(self.gel.diameter_mm * self.gel.px_per_mm) + 1
        kernel = np.ones((2 * margin + 1,) * 2, np.uint8)
        inner = cv2.erode(np.asarray(region, np.uint8), kernel)
        return centres[inner[r, c] > 0]

    def drag_px(self, xy: np.ndarray) -> np.ndarray:
        """The sheared frame's drag along the columns (px) at image points."""
        optics = self.renderer.optics
        rows_px, cols_px = self.map_x.shape
        u0, u1 = optics.u_range_rad
        u = u0 + (xy[:, 0] + 0.5) / cols_px * (u1 - u0)
        v = optics.patch_half_angle_rad * (1 - 2 * (xy[:, 1] + 0.5) / rows_px)
        du = optics.roller.r0_m * (u - np.mean(optics.u_range_rad))
        dv = np.asarray(optics.roller.radius_at(u)) * v
        drag_m = SHEAR_M * np.exp(-(du**2 + dv**2) / (2 * SHEAR_SIGMA_M**2))
        return drag_m * 1000 * self.gel.px_per_mm

    def peak_drag_px(self) -> float:
        return SHEAR_M * 1000 * self.gel.px_per_mm
