"""PNG pictures of scans: grey images written as they are, point clouds drawn as seen from
one side, coloured by depth (OpenCV alone: no plotting library)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

CLOUD_IMAGE_PX = (640, 480)  # width, height of a rendered point cloud
CLOUD_MARGIN_PX = 20


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write a grey (H x W) or RGB (H x W x 3) uint8 image; OSError if it cannot."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"PNG images here are 8-bit, got {image.dtype}")
    pixels = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    path = Path(path)
    if not cv2.imwrite(str(path), pixels):
        raise OSError(f"could not write {path}")
    return path


def render_cloud(
    points_m: np.ndarray,
    view_axis: int = 0,
    depth_axis: int | None = None,
    size_px: tuple[int, int] = CLOUD_IMAGE_PX,
) -> np.ndarray:
    """An RGB picture of `points_m` (N x 3) looking along `view_axis` (0, 1 or 2): the
    other two axes across and up the picture at one scale, each point a dot coloured by
    its coordinate along `depth_axis` (default the view axis), nearer points drawn last."""
    points = np.asarray(points_m, float)
    width, height = size_px
    picture = np.zeros((height, width, 3), np.uint8)
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        return picture
    across, up = [a for a in range(3) if a != view_axis]
    depth_axis = view_axis if depth_axis is None else depth_axis
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = max(hi[across] - lo[across], hi[up] - lo[up], 1e-9)
    scale = min(width, height) - 2 * CLOUD_MARGIN_PX
    x = CLOUD_MARGIN_PX + (points[:, across] - lo[across]) / span * scale
    x += (width - 2 * CLOUD_MARGIN_PX - (hi[across] - lo[across]) / span * scale) / 2
    y = height - CLOUD_MARGIN_PX - (points[:, up] - lo[up]) / span * scale
    depth = points[:, depth_axis]
    shade = (depth - depth.min()) / max(float(np.ptp(depth)), 1e-12)
    colours = cv2.applyColorMap((shade * 255).astype(np.uint8)[:, None], cv2.COLORMAP_VIRIDIS)
    colours = colours[:, 0, ::-1]
    order = np.argsort(depth)
    cols = np.clip(x[order].astype(int), 0, width - 1)
    rows = np.clip(y[order].astype(int), 0, height - 1)
    picture[rows, cols] = colours[order]
    return cv2.dilate(picture, np.ones((3, 3), np.uint8))  # the points a few pixels apart: no gaps
