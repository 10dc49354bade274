"""What the perception benches share: the simulated sensor's calibration, the report's
header, the simulator's ground truth on the gel, and the tally of marker matches.

Not a benchmark. `perception_accuracy.py` and `perception_speed.py` use all of it,
`marker_tracking.py` the tally; run as `.venv/bin/python bench/<name>.py`, a script's own
folder is on the import path, so they import this module by name, after `single_core`
(which must come before numpy). `perception_accuracy.py`'s docstring says how the truth
is worked out.
"""

from __future__ import annotations

import datetime
import hashlib
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from trrg_bt.drivers.sim.tactile.camera import (
    GEL_SPREAD_SIGMA_M,
    GRID_SHAPE,
    MAX_DEPTH_M,
    SHEAR_FALLOFF_SIGMA_M,
    sensor_fingerprint,
)
from trrg_bt.drivers.sim.tactile.gel_image import GelRenderer
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.runtime.launch import scene_opener
from trrg_bt.sensors.calibration.directory import (
    CALIBRATION_DIR_ENV,
    STAGES,
    CalibrationMissing,
    SensorCalibration,
    sensor_dir,
)
from trrg_bt.sensors.calibration.stages import SceneProcedures, calibrate
from trrg_bt.sensors.pipeline import TactilePipeline
from trrg_bt.sensors.roller_print import ENCODER_BAND_MM, MARKER_PITCH_MM

BACKEND = "sim"
FINGER = "A"
DEFAULT_ROOT = Path.home() / ".cache" / "trrg-bt" / "bench-calibration"
BALL_RADIUS_M = 0.004
PLACE_MARGIN_MM = 1.0  # the drawn contact stays this far inside the gel region
BUMP_SIGMA_M = 0.002
UNIFORM_RAMP_M = 0.0015  # the uniform shear ramps up over this from the encoder band
ROLL_PRESS_M = 0.001  # the rolling sequences' ball press (and perception_speed's pool's)
SHEAR_CUT = 0.02  # shear below this share of its peak is 0 (as the simulator cuts it)
ID_GATE_PX = 3.0  # a reference marker this close to a printed one is that one
FIXED_POINT_STEPS = 8


# --------------------------------------------------------------------------- calibration
def calibration_root(override: Path | None = None) -> Path:
    if override is not None:
        return override
    env = os.environ.get(CALIBRATION_DIR_ENV)
    return Path(env) if env else DEFAULT_ROOT


def load_calibration(
    root: Path, finger: str = FINGER, report: Callable[[str], None] = print
) -> tuple[SensorCalibration, str]:
    """The simulated sensor's calibration from `root`, made there first if missing (the
    same stages, scenes and files as `trrg-calibrate all --backend sim`)."""
    sensor_id = sensor_fingerprint()  # what SimBackend.sensor_id reports
    directory = sensor_dir(BACKEND, sensor_id, finger, root)
    try:
        return SensorCalibration.load(directory, finger, BACKEND), f"reused {directory}"
    except CalibrationMissing:
        pass
    report(f"  no calibration in {directory}: calibrating the simulated sensors (once)")
    start = time.perf_counter()
    ids = {f: sensor_id for f in FINGERS}
    calibrate(
        SceneProcedures(scene_opener(BACKEND)),
        BACKEND,
        ids,
        STAGES,
        root,
        report=lambda s: report("  " + s),
    )
    took = time.perf_counter() - start
    return SensorCalibration.load(directory, finger, BACKEND), f"made {directory} ({took:.0f} s)"


# --------------------------------------------------------------------------- machine facts
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def source_state() -> str:
    """The checkout's commit and which files under sensors/ differ from it."""
    repo = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        changed = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--", "sensors"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.split("\n")
    except (OSError, subprocess.SubprocessError):
        return "source: not a git checkout"
    files = [line[3:] for line in changed if line.strip()]
    digests = [
        f"{name} sha1 {hashlib.sha1((repo / name).read_bytes()).hexdigest()[:10]}"
        for name in files
        if (repo / name).is_file()
    ]
    return f"source: commit {commit}" + (
        f", uncommitted: {', '.join(digests)}" if digests else ", sensors/ as committed"
    )


def machine_facts(pinned: str) -> list[str]:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    return [
        f"  command: {shlex.join([sys.executable, *sys.argv])}",
        f"  {source_state()}",
        f"  {datetime.datetime.now().isoformat(timespec='seconds')}, {platform.node()},"
        f" {platform.platform()}",
        f"  {cpu_model()}, {os.cpu_count()} CPUs, {pinned}, load average"
        f" {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}",
        f"  Python {platform.python_version()}, numpy {version('numpy')}, scipy"
        f" {version('scipy')}, OpenCV {cv2.__version__}; BLAS/OpenMP/OpenCV threads 1",
    ]


# --------------------------------------------------------------------------- ground truth
@dataclass
class Scene:
    """What one frame is rendered from (maps on the patch grid, metres)."""

    angle_rad: float  # HAL sense
    depth_m: np.ndarray | None = None
    shear_m: np.ndarray | None = None
    ball: tuple[float, float, float] | None = None  # u0, v0 (rad), press (m)


class Truth:
    """The simulator's geometry on the patch grid and on the unwarped image's pixels."""

    def __init__(self, renderer: GelRenderer, pipeline: TactilePipeline):
        optics = renderer.optics
        self.renderer = renderer
        self.optics = optics
        self.roller = optics.roller
        self.unwarper = pipeline.unwarper
        self.px_per_mm = pipeline.px_per_mm
        self.region = pipeline.region
        self.u_axis, self.v_axis = optics.patch_grid(*GRID_SHAPE)
        grid_u, grid_v = np.meshgrid(self.u_axis, self.v_axis, indexing="ij")
        self.grid_u, self.grid_v = grid_u, grid_v
        self.grid_points = optics.surface_points(grid_u, grid_v)
        self.grid_normals = self.roller.normal(grid_u, grid_v)
        self.cell_u_m = self.roller.r0_m * (self.u_axis[1] - self.u_axis[0])
        self.cell_v_m = self.roller.mid_radius_m * (self.v_axis[1] - self.v_axis[0])
        uw = self.unwarper
        gi, gj = self.grid_coordinates(uw.u_grid_rad, uw.v_grid_rad)
        self.map_i, self.map_j = gi.astype(np.float32), gj.astype(np.float32)
        self.pixel_points = uw.surface_points_m
        self.pixel_normals = uw.surface_normals
        self.pixel_parallax = self.parallax(uw.u_grid_rad, uw.v_grid_rad)
        self.region_reach_px = cv2.distanceTransform(self.region.astype(np.uint8), cv2.DIST_L2, 5)
        a = renderer.appearance
        rows_m = a.marker_first_row_m + a.marker_pitch_u_m * np.arange(a.marker_rows)
        self.marker_u = -self.roller.u_max + rows_m / self.roller.r0_m
        self.marker_v_pitch = 2 * math.pi / a.marker_columns
        self.rows_per_rad = uw.rows / (2 * uw.v_max_rad)  # pattern rows per rad of roll
        self.pitch_px = MARKER_PITCH_MM * self.px_per_mm

    # --- fields -------------------------------------------------------------------------
    def grid_coordinates(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Fractional (row, column) of the patch grid at (u, v)."""
        (u0, u1), (v0, v1) = self.u_axis[[0, -1]], self.v_axis[[0, -1]]
        n_u, n_v = GRID_SHAPE
        gi = (np.asarray(u, float) - u0) / (u1 - u0) * (n_u - 1)
        gj = (np.asarray(v, float) - v0) / (v1 - v0) * (n_v - 1)
        return gi, gj

    def sample(self, grid_field: np.ndarray, u, v) -> np.ndarray:
        """Bilinear samples of a grid map (n_u x n_v or n_u x n_v x 2) at points (u, v)."""
        gi, gj = self.grid_coordinates(u, v)
        if grid_field.ndim == 2:
            return map_coordinates(grid_field, [gi, gj], order=1, mode="constant", cval=0.0)
        return np.stack(
            [
                map_coordinates(grid_field[..., c], [gi, gj], order=1, mode="constant", cval=0.0)
                for c in range(grid_field.shape[2])
            ],
            axis=-1,
        )

    def on_pixels(self, grid_field: np.ndarray) -> np.ndarray:
        """A grid map drawn into the unwarped image (bilinear, 0 off the patch)."""
        return cv2.remap(
            grid_field.astype(np.float32),
            self.map_j,
            self.map_i,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )

    def parallax(self, u, v) -> np.ndarray:
        """m of arc (along u, along v) the seen point moves per m of indentation (..., 2)."""
        o = self.optics
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        eye = o.mirror.reflect_points(o.camera_center)
        ray = o.surface_points(u, v) - eye
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
        n_out = self.roller.normal(u, v)
        e_u = np.stack([-np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1)
        e_v = np.stack([-np.sin(v), -np.cos(v), np.zeros_like(v)], -1)
        along_n = np.einsum("...k,...k->...", ray, n_out)
        return np.stack(
            [
                -np.einsum("...k,...k->...", ray, e_u) / along_n,
                -np.einsum("...k,...k->...", ray, e_v) / along_n,
            ],
            axis=-1,
        )

    # --- a ball press -------------------------------------------------------------------
    def ball_depth(self, u0: float, v0: float, press_m: float) -> np.ndarray:
        """The gel model's indentation (m) on the grid by a ball touching at (u0, v0)."""
        raw = np.clip(press_m - self._gap(self.grid_points, self.grid_normals, u0, v0), 0, None)
        raw = np.minimum(raw, MAX_DEPTH_M).astype(np.float32)
        depth = cv2.GaussianBlur(
            raw,
            (0, 0),
            sigmaX=GEL_SPREAD_SIGMA_M / self.cell_v_m,
            sigmaY=GEL_SPREAD_SIGMA_M / self.cell_u_m,
            borderType=cv2.BORDER_CONSTANT,
        )
        depth[depth < 1e-7] = 0.0
        return depth

    def contact_pixels(self, u0: float, v0: float, press_m: float) -> np.ndarray:
        """Unwarped pixels where the ball is inside the undeformed gel."""
        return self._gap(self.pixel_points, self.pixel_normals, u0, v0) < press_m

    def _gap(self, points, normals, u0, v0) -> np.ndarray:
        """Distance along each outward normal to the ball touching the surface at (u0, v0)
        (inf where the normal line misses it)."""
        centre = self.roller.point(u0, v0) + BALL_RADIUS_M * self.roller.normal(u0, v0)
        w = points - centre
        b = np.einsum("...k,...k->...", normals, w)
        c = np.einsum("...k,...k->...", w, w) - BALL_RADIUS_M**2
        disc = b * b - c
        with np.errstate(invalid="ignore"):
            gap = -b - np.sqrt(disc)
        return np.where(disc >= 0, gap, np.inf)

    def place_ball(self, press_m: float, rng: np.random.Generator) -> tuple[float, float]:
        """A random (u0, v0) whose contact (+ spread + margin) lies in the gel region."""
        reach_mm = math.sqrt(2 * BALL_RADIUS_M * press_m) * 1e3 + 3 * GEL_SPREAD_SIGMA_M * 1e3
        need_px = (reach_mm + PLACE_MARGIN_MM) * self.px_per_mm
        (u_lo, u_hi), (v_lo, v_hi) = self.optics.u_range_rad, self.optics.v_range_rad
        for _ in range(10_000):
            u0, v0 = rng.uniform(u_lo, u_hi), rng.uniform(v_lo, v_hi)
            col, row = self.unwarper.uv_to_pixel(u0, v0)
            c, r = round(float(col)), round(float(row))
            inside = 0 <= r < self.region.shape[0] and 0 <= c < self.region.shape[1]
            if inside and self.region_reach_px[r, c] >= need_px:
                return float(u0), float(v0)
        raise RuntimeError("no place in the gel region fits the ball's contact")

    # --- shear maps ---------------------------------------------------------------------
    def shear_bump(self, u0, v0, vector_m) -> np.ndarray:
        du = self.roller.r0_m * (self.grid_u - u0)
        dv = self.roller.radius_at(self.grid_u) * (self.grid_v - v0)
        g = np.exp(-(du * du + dv * dv) / (2 * BUMP_SIGMA_M**2))
        g[g < SHEAR_CUT] = 0.0
        return (g[..., None] * np.asarray(vector_m)[None, None, :]).astype(np.float32)

    def shear_uniform(self, vector_m) -> np.ndarray:
        """The whole gel moved alike, except the encoder band (a ramp from its edge)."""
        from_bottom = (self.grid_u + self.roller.u_max) * self.roller.r0_m
        start = ENCODER_BAND_MM[1] * 1e-3 + 0.001
        w = np.clip((from_bottom - start) / UNIFORM_RAMP_M, 0.0, 1.0)
        return (w[..., None] * np.asarray(vector_m)[None, None, :]).astype(np.float32)

    def shear_falloff(self, depth_m: np.ndarray, vector_m) -> np.ndarray:
        """The simulator's shear shape: the contact mask blurred by 1.5 mm, peak 1."""
        mask = (depth_m > 0).astype(np.float32)
        falloff = cv2.GaussianBlur(
            mask,
            (0, 0),
            sigmaX=SHEAR_FALLOFF_SIGMA_M / self.cell_v_m,
            sigmaY=SHEAR_FALLOFF_SIGMA_M / self.cell_u_m,
            borderType=cv2.BORDER_CONSTANT,
        )
        falloff /= falloff.max()
        falloff[falloff < SHEAR_CUT] = 0.0
        return (falloff[..., None] * np.asarray(vector_m)[None, None, :]).astype(np.float32)

    def centroid_uv(self, depth_mm: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
        """The depth-weighted centroid of `mask`'s pixels, (u, v) rad."""
        rows, cols = np.nonzero(mask)
        w = depth_mm[rows, cols]
        return self.unwarper.pixel_to_uv(float(cols @ w / w.sum()), float(rows @ w / w.sum()))

    def surface_error_mm(self, u, v, u_true, v_true) -> np.ndarray:
        """(along, around) mm on the surface from the true point to (u, v)."""
        along = (u - u_true) * self.roller.r0_m * 1e3
        around = (v - v_true) * float(self.roller.radius_at(u_true)) * 1e3
        return np.array([along, around])

    # --- frames -------------------------------------------------------------------------
    def render(self, scene: Scene, rng: np.random.Generator) -> np.ndarray:
        return self.renderer.render(scene.depth_m, scene.shear_m, -scene.angle_rad, rng)

    def depth_mm_on_pixels(self, depth_m: np.ndarray) -> np.ndarray:
        return 1e3 * self.on_pixels(depth_m).astype(np.float64)

    def line_of_sight_depth_mm(self, depth_m: np.ndarray) -> np.ndarray:
        """The indentation of the point each unwarped pixel sees (the renderer's parallax:
        pixel x shows the surface at x + d(x) p(x))."""
        uw = self.unwarper
        d = self.on_pixels(depth_m).astype(np.float64)
        u = uw.u_grid_rad + d * self.pixel_parallax[..., 0] / self.roller.r0_m
        v = uw.v_grid_rad + d * self.pixel_parallax[..., 1] / self.roller.radius_at(u)
        return 1e3 * self.sample(depth_m, u, v)

    def true_markers(self, reference_px: np.ndarray, scene: Scene):
        """For each reference marker: whether it is a printed one, where that one shows now
        (unwarped px) and its true displacement from where it shows undeformed (px)."""
        uw = self.unwarper
        u, v = uw.pixel_to_uv(reference_px[:, 0], reference_px[:, 1])
        u_p = self.marker_u[np.abs(u[:, None] - self.marker_u[None, :]).argmin(axis=1)]
        pitch = self.marker_v_pitch
        v_rotor = np.round((v + scene.angle_rad) / pitch - 0.5) * pitch + pitch / 2
        v_seen = v_rotor - scene.angle_rad
        col0, row0 = uw.uv_to_pixel(u_p, v_seen)
        still = np.column_stack([col0, row0])
        printed = np.linalg.norm(still - reference_px, axis=1) < ID_GATE_PX
        x_u, x_v = u_p.copy(), v_seen.copy()
        if scene.depth_m is not None or scene.shear_m is not None:
            r0 = self.roller.r0_m
            for _ in range(FIXED_POINT_STEPS):
                moved = np.zeros((len(u_p), 2))
                if scene.shear_m is not None:
                    moved += self.sample(scene.shear_m, x_u, x_v)
                if scene.depth_m is not None:
                    d = self.sample(scene.depth_m, x_u, x_v)
                    moved -= d[:, None] * self.parallax(x_u, x_v)
                x_u = u_p + moved[:, 0] / r0
                x_v = v_seen + moved[:, 1] / self.roller.radius_at(x_u)
        col1, row1 = uw.uv_to_pixel(x_u, x_v)
        now = np.column_stack([col1, row1])
        return printed, now, now - still


# --------------------------------------------------------------------------- marker tally
@dataclass
class Tally:
    """Counts over the frame pairs of one row of a table, for one matcher: mismatches and
    displacement errors against the true partners (-1: none)."""

    wrong: int = 0
    total: int = 0
    right_sq: list[np.ndarray] = field(default_factory=list)
    all_sq: list[np.ndarray] = field(default_factory=list)

    def add(self, match, truth, displacement, true_displacement) -> None:
        self.wrong += int(np.count_nonzero(match != truth))
        self.total += len(match)
        error_sq = ((displacement - true_displacement) ** 2).sum(axis=1)
        self.right_sq.append(error_sq[(match == truth) & (truth >= 0)])
        self.all_sq.append(error_sq[truth >= 0])

    def merge(self, other: Tally) -> None:
        self.wrong += other.wrong
        self.total += other.total
        self.right_sq += other.right_sq
        self.all_sq += other.all_sq

    @property
    def mismatch(self) -> float:
        return self.wrong / max(self.total, 1)

    def rmse(self, which: str) -> float:
        parts = self.right_sq if which == "right" else self.all_sq
        values = np.concatenate(parts) if parts else np.zeros(0)
        return float(np.sqrt(values.mean())) if len(values) else float("nan")
