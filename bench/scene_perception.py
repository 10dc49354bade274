"""Scene perception: the tactile pipeline on the simulator's task scenes, against its truth.

Each case is a task scene and a grip force: the pen and the sphere at 3, 5 and 8 N, the
cable at 2 and 4 N, the card deck at 2 and 4 N (its edge pinched). Per case, on a fresh sim backend
(`harness.make_sim(scene, --seed)`), a `TactileSensor` (the product's: calibration, pipeline
and all) is attached to each finger; for the card deck the arm first reaches in by
`DECK_APPROACH_M` at 50 mm/s; both fingers close with the case's force and settle 0.5 s
(`harness.grasp`); then 0.2 s of 100 Hz ticks poll both sensors after every step. The last
frame each finger gave is scored against the simulated camera's capture with the same
sequence number (`devices.cameras[f].truth`, what that frame was rendered from).

Per finger:

- **depth**: the true depth map (the capture's patch grid, `TactileOptics().patch_grid`)
  drawn into the unwarped image at each grid point's pixel (`Unwarper.uv_to_pixel`, the
  deepest where several fall on one), then grown by a 7 x 7 px dilation to close the gaps
  between grid points. Peak seen (`frame.depth_mm`) against peak true, mm and their ratio;
  RMSE over the true contact (true depth > 30 % of its peak), um.
- **centroid**: `frame.contact_centroid_px` against the true depth-weighted centroid (over
  true depth > 0.04 mm), distance in mm on the unwarped image (`px_per_mm`).
- **normal force**: `frame.normal_force_n` against the capture's `normal_force_n`.
- **seen**: how many of the frames polled after the settle reported a contact (all of them
  are touched: the shallowest, a pen at 3 N and the deck's edge at 2 N, should be seen in
  every one).
- **shear**: `frame.shear_n` against the capture's `tangential_force_n`, x along the roller
  (u) and y around it (v), N.
- **baseline, no parallax correction**: the pipeline takes the motion the indentation alone
  makes the markers seem to have (`pipeline.parallax.displacement_px(reference, depth)`) off
  the tracked displacements before turning them into shear. Both shears are recomputed
  here by the pipeline's own `marker_shear`, with and without that correction, from the
  frame (`marker_positions_px`, the raw `marker_displacements_px`, `depth_mm`, the contact
  centroid) and the contact mask the pipeline left for that frame
  (`pipeline.images.contact_mask`, taken right after the frame was made), times the
  calibrated `stiffness.shear_n`. The corrected one must equal `frame.shear_n` to 1e-9 N (a warning
  is printed if not); the uncorrected one is the baseline. The along-roller error
  |seen - true| is shown with and without the correction, and their ratio
  (corrected / uncorrected: below 1, the correction helps).

The summary gives the median and worst (farthest from 1) depth ratio, the median depth
RMSE and centroid error, the along-roller shear error with and without the correction
(mean over cases and fingers) and their ratio, and the wall time.

Calibration is the product's own: whatever `TactileSensor` loads, from
`$TRRG_BT_CALIBRATION_DIR` if set, else `~/.cache/trrg-bt/calibration`; if it is missing the
simulated sensors are calibrated first, once (~25 s), and cached there. `--calibration-dir`
sets the variable for this run. One thread (BLAS/OpenMP/OpenCV), pinned to CPU 0. Reports;
exits 0 whatever the numbers (1 on an error). About 20 s for the ten cases.

    .venv/bin/python bench/scene_perception.py [--seed 1] [--cases pen sphere ...]
        [--calibration-dir DIR]
"""

# ruff: noqa: E402  (one BLAS/OpenMP thread must be asked for before numpy is imported)
from __future__ import annotations

import single_core  # one thread per library: before numpy is imported

# isort: split

import argparse
import datetime
import math
import os
import platform
import shlex
import statistics
import sys
import time
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import cv2
import numpy as np

from trrg_bt.drivers.sim.backend import SimBackend
from trrg_bt.drivers.sim.harness import grasp, make_sim, move_by
from trrg_bt.drivers.sim.scenes import DECK_APPROACH_M
from trrg_bt.drivers.sim.tactile.camera import TactileCapture
from trrg_bt.drivers.sim.tactile.optics import TactileOptics
from trrg_bt.hal.tactile_frame import TactileFrame
from trrg_bt.hal.tick_loop import tick
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.runtime.launch import scene_opener
from trrg_bt.sensors.calibration.directory import CALIBRATION_DIR_ENV, calibration_root
from trrg_bt.sensors.contact import ContactFeatures
from trrg_bt.sensors.pipeline import TactilePipeline
from trrg_bt.sensors.tactile_sensor import TactileSensor
from trrg_bt.sensors.unwarp import Unwarper

cv2.setNumThreads(1)

CASES = (
    ("pen", 3.0),
    ("pen", 5.0),
    ("pen", 8.0),
    ("sphere", 3.0),
    ("sphere", 5.0),
    ("sphere", 8.0),
    ("cable", 2.0),
    ("cable", 4.0),
    ("card_deck", 2.0),
    ("card_deck", 4.0),
)
DEFAULT_SEED = 1
APPROACH_SPEED_M_S = 0.05  # the card deck's reach
SETTLE_S = 0.5  # after the fingers are told to close
POLL_S = 0.2  # ticks polling the sensors, after the settle
TRUTH_DILATE_PX = 7  # closes the gaps between the grid points drawn into the image
CONTACT_SHARE = 0.3  # the true contact: true depth above this share of its peak
CENTROID_DEPTH_MM = 0.04  # the true centroid weighs the depth above this
SHEAR_MATCH_N = 1e-9  # the recomputed corrected shear must equal frame.shear_n to this


# --------------------------------------------------------------------------- capture
@dataclass(frozen=True)
class Seen:
    """One finger's last frame with the contact mask the pipeline made it from."""

    frame: TactileFrame
    contact_mask: np.ndarray


@dataclass(frozen=True)
class Capture:
    """What one case gives one finger: the frame, its truth and the pipeline behind it."""

    seen: Seen
    truth: TactileCapture
    pipeline: TactilePipeline
    frames_with_contact: int  # of the frames polled after the settle
    frames: int


def run_case(scene: str, force_n: float, seed: int) -> dict[str, Capture]:
    """Grasp in `scene` with `force_n`, poll both tactile sensors, keep the last frames."""
    backend = make_sim(scene, seed)
    if not TactileSensor.calibrated(backend):  # as a run's launch would
        TactileSensor.calibrate(backend, scene_opener(backend.name))
    sensors = {finger: TactileSensor(backend, finger) for finger in FINGERS}
    if scene == "card_deck":
        move_by(backend, (DECK_APPROACH_M, 0.0, 0.0), speed_m_s=APPROACH_SPEED_M_S)
    grasp(backend, force_n, settle_s=SETTLE_S)
    last: dict[str, Seen] = {}
    counts = {finger: [0, 0] for finger in FINGERS}  # frames with a contact, frames

    def poll(sim: SimBackend) -> None:
        for finger, sensor in sensors.items():
            frame = sensor.poll(sim.clock.now_s())
            if frame is not None and not frame.quality.stale:  # a stale one repeats the last
                last[finger] = Seen(frame, sensor.pipeline.images.contact_mask)
                counts[finger][0] += bool(frame.contact)
                counts[finger][1] += 1

    tick(backend, POLL_S, each=poll)
    captures = {}
    for finger in FINGERS:
        if finger not in last:
            raise RuntimeError(f"{scene} {force_n:g} N: finger {finger} gave no frame")
        seen = last[finger]
        truth = capture_of(backend, finger, seen.frame.sequence)
        captures[finger] = Capture(seen, truth, sensors[finger].pipeline, *counts[finger])
    return captures


def capture_of(backend: SimBackend, finger: str, sequence: int) -> TactileCapture:
    for capture in backend.devices.cameras[finger].truth:
        if capture.sequence == sequence:
            return capture
    raise RuntimeError(f"finger {finger}: no capture with sequence {sequence} in the truth")


# --------------------------------------------------------------------------- ground truth
def true_depth_mm(capture: TactileCapture, unwarper: Unwarper) -> np.ndarray:
    """The capture's depth map drawn into the unwarped image, mm (0 where flat)."""
    image = np.zeros((unwarper.rows, unwarper.cols))
    if capture.depth_m is None:
        return image
    u, v = np.meshgrid(*TactileOptics().patch_grid(*capture.depth_m.shape), indexing="ij")
    cols, rows = unwarper.uv_to_pixel(u, v)
    inside = (cols >= 0) & (cols < unwarper.cols) & (rows >= 0) & (rows < unwarper.rows)
    pixels = (rows[inside].astype(int), cols[inside].astype(int))
    np.maximum.at(image, pixels, capture.depth_m[inside] * 1000.0)
    return cv2.dilate(image, np.ones((TRUTH_DILATE_PX, TRUTH_DILATE_PX), np.uint8))


def weighted_centroid_px(depth_mm: np.ndarray) -> tuple[float, float] | None:
    """(col, row) of the depth-weighted centroid over depth > CENTROID_DEPTH_MM."""
    rows, cols = np.nonzero(depth_mm > CENTROID_DEPTH_MM)
    if len(rows) == 0:
        return None
    weights = depth_mm[rows, cols]
    return float(cols @ weights / weights.sum()), float(rows @ weights / weights.sum())


# --------------------------------------------------------------------------- shear
def recomputed_shear_n(
    pipeline: TactilePipeline, seen: Seen
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(corrected, uncorrected) shear, N, from the frame's markers through the pipeline's
    own `marker_shear`: with and without the parallax of the indentation taken off."""
    frame = seen.frame
    if not frame.contact:
        return (0.0, 0.0), (0.0, 0.0)
    contact = ContactFeatures(True, seen.contact_mask, centroid_px=frame.contact_centroid_px)
    stiffness = pipeline.calibration.stiffness

    def shear_n(parallax: bool) -> tuple[float, float]:
        features = pipeline.marker_shear(
            frame.marker_positions_px,
            frame.marker_displacements_px,
            frame.depth_mm,
            contact,
            parallax=parallax,
        )
        return stiffness.shear_n(features.shear_mm)

    return shear_n(True), shear_n(False)


# --------------------------------------------------------------------------- scores
@dataclass(frozen=True)
class Score:
    """One finger of one case: seen against true."""

    scene: str
    force_n: float
    finger: str
    peak_seen_mm: float
    peak_true_mm: float
    rmse_um: float  # nan: no true contact
    centroid_mm: float  # nan: no contact seen or none true
    area_mm2: float
    normal_seen_n: float
    normal_true_n: float
    shear_seen_n: tuple[float, float]  # frame.shear_n
    shear_true_n: tuple[float, float]
    shear_uncorrected_n: tuple[float, float]
    shear_mismatch_n: float  # max |recomputed corrected - frame.shear_n|
    frames_with_contact: int  # of the polled frames
    frames: int

    @property
    def depth_ratio(self) -> float:
        return ratio(self.peak_seen_mm, self.peak_true_mm)

    @property
    def along_error_n(self) -> float:
        return abs(self.shear_seen_n[0] - self.shear_true_n[0])

    @property
    def along_error_uncorrected_n(self) -> float:
        return abs(self.shear_uncorrected_n[0] - self.shear_true_n[0])


def ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator != 0 else math.nan


def score(scene: str, force_n: float, finger: str, capture: Capture) -> Score:
    frame, pipeline = capture.seen.frame, capture.pipeline
    seen_mm, true_mm = frame.depth_mm, true_depth_mm(capture.truth, pipeline.unwarper)
    peak_true = float(true_mm.max())
    rmse_um = math.nan
    if peak_true > 0:
        contact = true_mm > CONTACT_SHARE * peak_true
        rmse_um = 1000.0 * float(np.sqrt(np.mean((seen_mm[contact] - true_mm[contact]) ** 2)))
    centroid_mm = math.nan
    true_centroid = weighted_centroid_px(true_mm)
    if frame.contact and true_centroid is not None:
        offset = np.subtract(frame.contact_centroid_px, true_centroid)
        centroid_mm = float(np.hypot(*offset)) / pipeline.px_per_mm
    corrected, uncorrected = recomputed_shear_n(pipeline, capture.seen)
    mismatch = float(np.max(np.abs(np.subtract(corrected, frame.shear_n))))
    return Score(
        scene=scene,
        force_n=force_n,
        finger=finger,
        peak_seen_mm=float(seen_mm.max()),
        peak_true_mm=peak_true,
        rmse_um=rmse_um,
        centroid_mm=centroid_mm,
        area_mm2=frame.contact_area_mm2,
        normal_seen_n=frame.normal_force_n,
        normal_true_n=capture.truth.normal_force_n,
        shear_seen_n=(float(frame.shear_n[0]), float(frame.shear_n[1])),
        shear_true_n=(
            float(capture.truth.tangential_force_n[0]),
            float(capture.truth.tangential_force_n[1]),
        ),
        shear_uncorrected_n=uncorrected,
        shear_mismatch_n=mismatch,
        frames_with_contact=capture.frames_with_contact,
        frames=capture.frames,
    )


def nan_median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return statistics.median(finite) if finite else math.nan


def worst_ratio(values: list[float]) -> float:
    """The ratio farthest from 1 (in log terms: 0.5 and 2 are equally far; 0 is farthest)."""
    finite = [v for v in values if math.isfinite(v) and v >= 0]
    return max(finite, key=lambda v: abs(math.log(v)) if v > 0 else math.inf, default=math.nan)


# --------------------------------------------------------------------------- report
def header_lines(pinned: str, seed: int) -> list[str]:
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return [
        f"  command: {shlex.join([sys.executable, *sys.argv])}",
        f"  {now}; {platform.machine()}, {os.cpu_count()} CPUs, Python"
        f" {platform.python_version()}, mujoco {version('mujoco')}, OpenCV {cv2.__version__};"
        f" {pinned}; load average {load:.2f}",
        f"  seed {seed}; calibration root {calibration_root()}"
        f" (${CALIBRATION_DIR_ENV} {'set' if os.environ.get(CALIBRATION_DIR_ENV) else 'unset'})",
        f"  settle {SETTLE_S:g} s, then {POLL_S:g} s polling; true contact > {CONTACT_SHARE:.0%}"
        f" of the true peak, true centroid over > {CENTROID_DEPTH_MM:g} mm",
    ]


def case_label(s: Score) -> str:
    return f"{s.scene:<10} {s.force_n:>4.1f} {s.finger:>2}"


def print_table(header: str, rows) -> None:
    """A header, a rule as wide, and the rows."""
    print(header)
    print("-" * len(header))
    for row in rows:
        print(row)


def print_depth_table(scores: list[Score]) -> None:
    print("Depth, contact and normal force (seen / true)")
    header = (
        f"{'scene':<10} {'N':>4} {'f':>2} {'peak mm':>13} {'ratio':>6} {'RMSE um':>8}"
        f" {'centroid mm':>12} {'area mm2':>9} {'normal N':>12} {'ratio':>6} {'seen':>6}"
    )
    print_table(
        header,
        (
            f"{case_label(s)} {s.peak_seen_mm:>6.3f}/{s.peak_true_mm:<6.3f} {s.depth_ratio:>6.2f}"
            f" {s.rmse_um:>8.0f} {s.centroid_mm:>12.2f} {s.area_mm2:>9.1f}"
            f" {s.normal_seen_n:>5.2f}/{s.normal_true_n:<6.2f}"
            f" {ratio(s.normal_seen_n, s.normal_true_n):>6.2f}"
            f" {f'{s.frames_with_contact}/{s.frames}':>6}"
            for s in scores
        ),
    )


def print_shear_table(scores: list[Score]) -> None:
    print("\nShear, N: x along the roller, y around it (seen / true); x uncorrected: without")
    print("the parallax correction; along-roller error |seen - true| with and without it")
    header = (
        f"{'scene':<10} {'N':>4} {'f':>2} {'x seen/true':>14} {'y seen/true':>14}"
        f" {'x uncorr.':>9} {'err corr.':>9} {'err uncorr.':>11} {'ratio':>6}"
    )
    print_table(
        header,
        (
            f"{case_label(s)} {s.shear_seen_n[0]:>+6.2f}/{s.shear_true_n[0]:<+7.2f}"
            f" {s.shear_seen_n[1]:>+6.2f}/{s.shear_true_n[1]:<+7.2f}"
            f" {s.shear_uncorrected_n[0]:>+9.2f} {s.along_error_n:>9.3f}"
            f" {s.along_error_uncorrected_n:>11.3f}"
            f" {ratio(s.along_error_n, s.along_error_uncorrected_n):>6.2f}"
            for s in scores
        ),
    )


def print_shear_by_case(scores: list[Score]) -> tuple[float, float]:
    """Along-roller shear error per case (mean of the fingers) and over all; returns the
    overall (corrected, uncorrected) means."""
    print("\nAlong-roller shear error, N, mean over the fingers (ratio: corrected / uncorrected)")
    header = f"{'scene':<10} {'N':>4} {'corrected':>10} {'uncorrected':>12} {'ratio':>6}"
    cases: dict[tuple[str, float], list[Score]] = {}
    for s in scores:
        cases.setdefault((s.scene, s.force_n), []).append(s)
    rows = []
    for (scene, force_n), group in cases.items():
        corrected = statistics.fmean(s.along_error_n for s in group)
        uncorrected = statistics.fmean(s.along_error_uncorrected_n for s in group)
        rows.append(
            f"{scene:<10} {force_n:>4.1f} {corrected:>10.3f} {uncorrected:>12.3f}"
            f" {ratio(corrected, uncorrected):>6.2f}"
        )
    print_table(header, rows)
    corrected = statistics.fmean(s.along_error_n for s in scores)
    uncorrected = statistics.fmean(s.along_error_uncorrected_n for s in scores)
    print(
        f"{'all':<15} {corrected:>10.3f} {uncorrected:>12.3f} {ratio(corrected, uncorrected):>6.2f}"
    )
    return corrected, uncorrected


def print_summary(scores: list[Score], shear: tuple[float, float], wall_s: float) -> None:
    ratios = [s.depth_ratio for s in scores]
    centroids = [s.centroid_mm for s in scores]
    mismatch = max(s.shear_mismatch_n for s in scores)
    corrected, uncorrected = shear
    cases = len(scores) // len(FINGERS)
    print(f"\nSummary ({len(scores)} frames: {cases} cases x {len(FINGERS)} fingers)")
    rmse_um = nan_median([s.rmse_um for s in scores])
    print(
        f"  peak depth ratio seen/true: median {nan_median(ratios):.2f},"
        f" worst {worst_ratio(ratios):.2f} (farthest from 1)"
    )
    print(f"  depth RMSE in the true contact: median {rmse_um:.0f} um")
    every = sum(s.frames_with_contact == s.frames for s in scores)
    print(
        f"  contact seen in every polled frame: {every} of {len(scores)} (case, finger) pairs;"
        f" in {sum(s.frames_with_contact for s in scores)} of {sum(s.frames for s in scores)}"
        " frames"
    )
    print(
        f"  contact centroid error: median {nan_median(centroids):.2f} mm"
        f" ({sum(math.isfinite(c) for c in centroids)} frames with a contact seen and true)"
    )
    print(
        f"  along-roller shear error: {corrected:.3f} N corrected, {uncorrected:.3f} N"
        f" uncorrected (mean), ratio {ratio(corrected, uncorrected):.2f}"
    )
    print(
        f"  recomputed corrected shear vs frame.shear_n: max |difference| {mismatch:.1e} N"
        f" ({'matches' if mismatch <= SHEAR_MATCH_N else 'MISMATCH'} to {SHEAR_MATCH_N:g} N)"
    )
    print(f"  wall time {wall_s:.1f} s")


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    scenes = sorted({scene for scene, _ in CASES})
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="scene seed (1)")
    parser.add_argument(
        "--cases", nargs="+", choices=scenes, metavar="SCENE", help=f"scenes to keep: {scenes}"
    )
    parser.add_argument(
        "--calibration-dir",
        type=Path,
        default=None,
        help=f"sets ${CALIBRATION_DIR_ENV} (default: as the environment has it)",
    )
    args = parser.parse_args(argv)
    if args.calibration_dir is not None:  # read when a sensor loads, so before any is made
        os.environ[CALIBRATION_DIR_ENV] = str(args.calibration_dir)
    cases = [case for case in CASES if args.cases is None or case[0] in args.cases]

    pinned = single_core.pin_to_one_core()
    start = time.perf_counter()
    print("Scene perception: the tactile pipeline on the sim's task scenes vs its ground truth")
    for line in header_lines(pinned, args.seed):
        print(line)
    print()
    scores: list[Score] = []
    for scene, force_n in cases:
        case_start = time.perf_counter()
        captures = run_case(scene, force_n, args.seed)
        for finger in FINGERS:
            result = score(scene, force_n, finger, captures[finger])
            if result.shear_mismatch_n > SHEAR_MATCH_N:
                print(
                    f"  WARNING: {scene} {force_n:g} N {finger}: recomputed corrected shear"
                    f" differs from frame.shear_n by {result.shear_mismatch_n:.2e} N"
                )
            scores.append(result)
        print(f"  {scene} {force_n:g} N: {time.perf_counter() - case_start:.1f} s", flush=True)
    print()
    print_depth_table(scores)
    print_shear_table(scores)
    shear = print_shear_by_case(scores)
    print_summary(scores, shear, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
