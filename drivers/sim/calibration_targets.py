"""Calibration images for the simulated tactile camera: a checkerboard held where the
sensing patch is, seen through the mirror, as on the paper's calibration tool (Fig. 7B).

Perception calibrates from these images alone (cv2.findChessboardCorners, then
cv2.calibrateCamera), never from the simulator's optics numbers.

Pattern convention: "7 x 8" is counted in inner corners. OpenCV's pattern size is
(8, 7): 8 inner corners along a row (the board's x), 7 along a column (its y), i.e. a
board of 9 x 8 squares. `Checkerboard.object_points` lists the corners in the order
findChessboardCorners reports them (row by row, x fastest), in the board's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .gel_image import MJPG_STREAMER_QUALITY, jpeg_round_trip
from .tactile_optics import TactileOptics


@dataclass(frozen=True)
class Checkerboard:
    """A printed checkerboard; its frame has its origin at the first inner corner, x along
    a row of 8 inner corners, y along a column of 7, z out of the back of the print."""

    pattern_size: tuple[int, int] = (8, 7)  # inner corners (per row, per column), OpenCV order
    square_m: float = 0.0030
    border_squares: float = 1.0  # white margin round the squares

    def object_points(self) -> np.ndarray:
        """Inner corners (N x 3, float32, m) in the board frame, OpenCV's order."""
        cols, rows = self.pattern_size
        x, y = np.meshgrid(np.arange(cols), np.arange(rows))
        pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1) * self.square_m
        return pts.astype(np.float32)

    def outline_m(self) -> np.ndarray:
        """The print's four corners (4 x 3, board frame), white border included."""
        cols, rows = self.pattern_size
        m = (1 + self.border_squares) * self.square_m
        x0, x1 = -m, (cols - 1) * self.square_m + m
        y0, y1 = -m, (rows - 1) * self.square_m + m
        return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)


@dataclass(frozen=True)
class BoardPose:
    """Where a board is in the stator frame: p_stator = rotation @ p_board + origin_m."""

    rotation: np.ndarray
    origin_m: np.ndarray

    def transform(self, points_board: np.ndarray) -> np.ndarray:
        return np.asarray(points_board, float) @ self.rotation.T + self.origin_m


def facing_pose(
    board: Checkerboard,
    center_m: tuple[float, float, float],
    tilt_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> BoardPose:
    """A board centred at `center_m` (stator frame), its print facing the rolling axis
    (like a sheet laid on the sensing patch at v = 0), rows along the roller; then turned
    by `tilt_rad` (rotation vector, stator frame) about its centre."""
    # board x along the roller (+z), y around it (-y stator, i.e. +v), print towards -x
    base = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]).T
    turn, _ = cv2.Rodrigues(np.asarray(tilt_rad, float).reshape(3, 1))
    rotation = turn @ base
    cols, rows = board.pattern_size
    middle = np.array([(cols - 1) / 2, (rows - 1) / 2, 0.0]) * board.square_m
    return BoardPose(rotation, np.asarray(center_m, float) - rotation @ middle)


def tool_poses(optics: TactileOptics, board: Checkerboard) -> list[BoardPose]:
    """The calibration tool's two known mounting positions on the stator (extrinsics):
    flat on the sensing patch at mid-length, and the same turned 20 deg about the axis."""
    radius = optics.roller.mid_radius_m
    flat = facing_pose(board, (radius, 0.0, 0.0))
    turned = facing_pose(
        board, (radius * math.cos(0.35), -radius * math.sin(0.35), 0.0), (0, 0, -0.35)
    )
    return [flat, turned]


def calibration_poses(
    optics: TactileOptics, board: Checkerboard, count: int, rng: np.random.Generator
) -> list[BoardPose]:
    """`count` varied board poses over the sensing patch, each wholly seen in the mirror
    (tilted up to ~30 deg, shifted along and around the roller, nearer and farther)."""
    poses: list[BoardPose] = []
    margin_px = 12
    w, h = optics.lens.width_px, optics.lens.height_px
    for _ in range(200 * count):
        if len(poses) == count:
            break
        center = (
            rng.uniform(0.013, 0.022),
            rng.uniform(-0.004, 0.004),
            rng.uniform(-0.012, 0.012),
        )
        tilt = (rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5))
        pose = facing_pose(board, center, tilt)
        outline = pose.transform(_outline_samples(board))
        pixels, visible = optics.project_points(outline)
        inside = (pixels[:, 0] > margin_px) & (pixels[:, 0] < w - margin_px)
        inside &= (pixels[:, 1] > margin_px) & (pixels[:, 1] < h - margin_px)
        if visible.all() and inside.all():
            poses.append(pose)
    if len(poses) < count:
        raise RuntimeError(f"found only {len(poses)} of {count} board poses in view")
    return poses


def render_checkerboard(
    optics: TactileOptics,
    board: Checkerboard,
    pose: BoardPose,
    rng: np.random.Generator | None = None,
    jpeg_quality: int | None = MJPG_STREAMER_QUALITY,
    noise_dn: float = 2.0,
) -> np.ndarray:
    """The raw frame (uint8 RGB) of the board at `pose`, lit by room light, seen in the
    mirror of the bare stator (no rotor or gel yet, as on the calibration tool)."""
    m = optics.pixel_surface_map
    normal = pose.rotation[:, 2]
    denom = m.view_dir @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((pose.origin_m - m.mirror_hit_m) @ normal) / denom
    with np.errstate(invalid="ignore"):
        mirror_pixels = optics.mirror.contains(m.mirror_along_m, m.mirror_lateral_m)
    hit = m.mirror_hit_m + t[..., None] * m.view_dir
    local = (hit - pose.origin_m) @ pose.rotation  # board coordinates
    on_board = mirror_pixels & (t > 0)
    x, y = local[..., 0] / board.square_m, local[..., 1] / board.square_m
    # each pixel's footprint on the board, in squares (for box-filtered edges)
    fx = np.abs(np.gradient(x, axis=1)) + np.abs(np.gradient(x, axis=0))
    fy = np.abs(np.gradient(y, axis=1)) + np.abs(np.gradient(y, axis=0))
    fx = np.nan_to_num(np.clip(fx, 1e-3, 1.0), nan=1.0)
    fy = np.nan_to_num(np.clip(fy, 1e-3, 1.0), nan=1.0)
    cols, rows = board.pattern_size
    b = board.border_squares
    # box-filtered coverage of the black squares and of the print (board x + 1 in [0, cols + 1))
    rect_x, wave_x = _filtered_band(x + 1, fx, cols + 1)
    rect_y, wave_y = _filtered_band(y + 1, fy, rows + 1)
    black_cover = (rect_x * rect_y - wave_x * wave_y) / 2
    print_x, _ = _filtered_band(x + 1 + b, fx, cols + 1 + 2 * b)
    print_y, _ = _filtered_band(y + 1 + b, fy, rows + 1 + 2 * b)
    white, black, room, housing = 205.0, 28.0, 70.0, 30.0
    value = room + (white - room) * print_x * print_y - (white - black) * black_cover
    value = np.where(on_board, value, room)
    value = np.where(mirror_pixels, value, housing)
    value = cv2.GaussianBlur(np.nan_to_num(value, nan=room), (0, 0), 0.6)  # lens blur
    value *= optics.vignetting(*optics.pixel_normalised)
    image = np.repeat(value[..., None], 3, axis=2) * np.array([1.0, 0.98, 0.93])
    if rng is not None:
        image += rng.normal(0.0, noise_dn, image.shape)
    image = np.clip(np.round(image), 0, 255).astype(np.uint8)
    if jpeg_quality is not None:
        image = jpeg_round_trip(image, jpeg_quality)
    return image


def _filtered_band(q: np.ndarray, width: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Box-filtered over `width`: the indicator of [0, n), and a +-1 square wave of period 2
    (+1 on (0, 1)) times that indicator."""

    def wave_integral(x):
        return 1.0 - np.abs(np.mod(x, 2.0) - 1.0)

    hi, lo = np.clip(q + width / 2, 0, n), np.clip(q - width / 2, 0, n)
    return (hi - lo) / width, (wave_integral(hi) - wave_integral(lo)) / width


def _outline_samples(board: Checkerboard) -> np.ndarray:
    corners = board.outline_m()
    edges = [np.linspace(corners[i], corners[(i + 1) % 4], 12) for i in range(4)]
    return np.vstack(edges)
