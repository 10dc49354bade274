"""Perception accuracy: the whole tactile pipeline on the simulator's ground truth, with the
paper's Random Optimization tracker (RO) and the nearest-neighbour baseline (NN) side by side.

Calibration is the product's: `trrg_bt.sensors.calibration.stages.calibrate` on the simulator's
calibration scenes, into `$TRRG_BT_CALIBRATION_DIR` if set, else
`~/.cache/trrg-bt/bench-calibration` (made once, ~40 s, then reused; `--calibration-dir` to
choose). Two `TactilePipeline`s for finger A process every frame: RO as shipped, and NN with
`markers.track_nearest` (gate: half a marker pitch, 8 px) in place of `markers.track` (each
pipeline is given its tracker, wrapped to keep what the tracker was given and returned,
which `TactileFrame` does not carry). The calibration, the ground truth below and the
marker tally are `perception_shared.py`'s.

Frames are rendered by the simulator's `GelRenderer` (`shared_renderer()`, with its sensor
noise and the stream's JPEG) from maps on the simulator's patch grid
(`TactileOptics().patch_grid(*GRID_SHAPE)`), at known roller angles (the HAL's sense; the
renderer is given -angle, as the simulated camera does):

- **no contact**: random angles, a flat gel.
- **ball presses** (scored): a 4 mm radius ball touching the undeformed gel at a random
  (u, v), pressed 0.5-1.5 mm (evenly spread), random angle, no shear. Depth as the
  simulator's gel model forms it: the gap g along each grid point's normal to the ball,
  clip(press - g, 0, 3 mm), blurred by the gel's 0.3 mm spread (`GEL_SPREAD_SIGMA_M`).
  Places are drawn where the contact, the spread and a 1 mm margin lie in the pipeline's gel
  region (off the encoder band and the rim), anywhere else on the patch.
- **shallow presses** (diagnostic, not scored): 0.2-0.4 mm, the depths the calibration's
  2-6.5 N presses reach, placed where the calibration scene presses (along and around
  ranges of `scenes.CALIB_BALL_*_RANGE_M`): the photometric model on its own ground.
- **rolling** (scored): 16-frame sequences with the roller turning 0 to 7.5 px of pattern
  a frame at mid-length (half a marker pitch is 7.8 px), so marker rows enter and leave the
  image: no contact; a Gaussian shear bump (sigma 2 mm) swinging up to 0.6 mm (4.8 px) with
  a 6-frame period; the whole gel beyond the encoder band sheared alike up to 0.9 mm (7.2
  px; a 1.5 mm ramp to 0 at the band, which must not move); a 1 mm ball press with the
  simulator's shear falloff (contact blurred by 1.5 mm) swinging up to 0.45 mm.
- **stress** (shown, not scored): a 1.2 mm shear bump, and a 1.5 mm press with 0.6 mm of
  shear, at 0 and 7.5 px a frame.

Truth and scores:

- Reference index: the table's `angle_rad` is relative to its reference 0, so its origin is
  estimated first from 16 extra no-contact frames at known angles (true angle minus
  `ReferenceTable.match_angle_rad` of a full-search lookup, circular median; the spread of
  the 16 is printed). Reference k's true angle is then origin + angle_rad[k]; a frame is
  exact when its index is the reference nearest its true angle, "tie" when within 0.1 px of
  as near. Every frame of every set counts.
- Depth: the true depth drawn into the unwarped image by bilinear interpolation of the grid
  at each pixel's (u, v) (`Unwarper.u_grid_rad`, `v_grid_rad`), mm; the true contact is
  where the ball's surface is inside the undeformed gel (the gap at each pixel's own surface
  point, along its normal, below the press). RMSE pooled over every contact pixel of every
  press; "gain" is the least-squares scale of seen on true depth in the contact. Beside it,
  a diagnostic: the RMSE against the depth of the point each pixel sees along the camera's
  oblique line of sight (the renderer's parallax, redone from `TactileOptics`), i.e. what
  is left once that parallax is forgiven.
- Contact centroid: the true depth-weighted centroid over the true contact, against
  `TactileFrame.contact_centroid_uv`; error on the surface in mm (R0 du along, r(u) dv
  around); RMS over the presses with a contact found (the count is printed). Also shown
  against the line-of-sight depth's centroid.
- False contacts: frames reporting a contact among the no-contact frames and the rolling
  frames with nothing touching (the "roll" sequences, every speed).
- Markers: each reference marker the pipeline tracks (detected in the matched reference,
  shifted by the row offset) is identified with a printed one (the rotor's 26 x 64 grid at
  the frame's true angle, within 3 px; else spurious). Where that printed marker shows now:
  the point x with x + d(x) p(x) - s(x) = the printed point (the renderer's texture lookup:
  shear s, parallax p of the indentation d), by fixed-point iteration; its true displacement
  is that minus where it shows undeformed. Its true partner is the current detection within
  4 px of there (none: it left the image, is masked or was not detected). Mismatch: wrong
  partner, a partner where there is none, or none where there is one, over the reference
  markers; displacement RMSE over the correct matches ("right") and over every marker with a
  true partner ("all": filled-in displacements included).

Targets: reference index exact >= 99 % of frames; depth RMSE <= 50 um in the contact for
0.5-1.5 mm presses; centroid error <= 0.5 mm (RMS); mismatch <= 0.5 % and displacement error
<= 0.2 px (RMSE over correct matches) on the scored rolling sequences. Fixed seeds; one
thread (BLAS/OpenMP/OpenCV), pinned to CPU 0. Reports; exits 0 whatever the numbers (1 on
an error). About a minute on one core (plus the calibration once).

    .venv/bin/python bench/perception_accuracy.py [--presses 120] [--roll-frames 16]
        [--no-contact 60] [--shallow 24] [--seed 0] [--calibration-dir DIR]
"""

# ruff: noqa: E402  (one BLAS/OpenMP thread must be asked for before numpy is imported)
from __future__ import annotations

import single_core  # one thread per library: before numpy is imported

# isort: split

import argparse
import math
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from perception_shared import (  # the calibration, ground truth and tally the benches share
    BALL_RADIUS_M,
    FINGER,
    ROLL_PRESS_M,
    Scene,
    Tally,
    Truth,
    calibration_root,
    load_calibration,
    machine_facts,
)
from scipy.spatial import cKDTree

from trrg_bt.drivers.sim.scenes import CALIB_BALL_ALONG_RANGE_M, CALIB_BALL_HEIGHT_RANGE_M
from trrg_bt.drivers.sim.tactile.camera import GRID_SHAPE, shared_renderer
from trrg_bt.sensors import markers
from trrg_bt.sensors.calibration.directory import SensorCalibration
from trrg_bt.sensors.contact import DEFAULT_CONTACT_DEPTH_MM
from trrg_bt.sensors.pipeline import TactilePipeline

cv2.setNumThreads(1)

PRESS_RANGE_M = (0.0005, 0.0015)
SPEEDS_PX = (0.0, 2.0, 4.0, 6.0, 7.0, 7.5)  # pattern rows a frame at mid-length
SWING_PERIOD = 6  # frames
STRESS_SPEEDS_PX = (0.0, 7.5)
SHALLOW_RANGE_M = (0.0002, 0.0004)  # what the calibration's 2-6.5 N presses reach
ORIGIN_FRAMES = 16
TIE_PX = 0.1
PARTNER_GATE_PX = 4.0  # a current detection this close to the true position is the partner
TARGET_EXACT = 0.99
TARGET_DEPTH_UM = 50.0
TARGET_CENTROID_MM = 0.5
TARGET_MISMATCH = 0.005
TARGET_DISPLACEMENT_PX = 0.2
TRACKERS = ("RO", "NN")
SECTIONS = ("no contact", "ball presses", "shallow presses", "rolling", "rolling, stress")
VERDICT = {True: "PASS", False: "FAIL"}


@dataclass(frozen=True)
class RollCase:
    """A rolling sequence's contact: its shear map, swing amplitude and ball press."""

    shear: str  # "none", "bump" (Gaussian), "uniform" (beyond the band), "falloff" (sim's)
    shear_m: float = 0.0
    press_m: float = 0.0


SEQUENCES = {  # scored against the targets
    "roll": RollCase("none"),
    "roll + shear bump": RollCase("bump", 0.0006),
    "roll + uniform shear": RollCase("uniform", 0.0009),
    "roll + press + shear": RollCase("falloff", 0.00045, ROLL_PRESS_M),
}
STRESS = {  # beyond them: shown, not scored
    "roll + 1.2 mm shear bump": RollCase("bump", 0.0012),
    "roll + 1.5 mm press + 0.6 mm shear": RollCase("falloff", 0.0006, 0.0015),
}


# --------------------------------------------------------------------------- trackers
class RecordingTracker:
    """The `MarkerTracker` each pipeline here is given: RO (`markers.track`, as shipped) or
    NN (`markers.track_nearest`, gated at half a marker pitch); keeps what it was given
    (reference and current xy) and returned on its last call, which `TactileFrame` does not
    carry."""

    def __init__(self, name: str, pitch_px: float):
        self.name = name
        self.gate_px = pitch_px / 2
        self.last = None

    def __call__(self, reference, current_xy, **settings):
        if self.name == "NN":
            result = markers.track_nearest(reference, current_xy, self.gate_px)
        else:
            result = markers.track(reference, current_xy, **settings)
        xy = reference.xy if isinstance(reference, markers.ReferenceMarkers) else reference
        self.last = TrackCall(np.asarray(xy, float), np.asarray(current_xy, float), result)
        return result


@dataclass(frozen=True)
class TrackCall:
    reference_xy: np.ndarray  # as the pipeline passed them (shifted by the row offset)
    current_xy: np.ndarray
    result: markers.MarkerTrack


@dataclass
class Perceiver:
    """One pipeline with its tracker."""

    name: str
    pipeline: TactilePipeline
    tracker: RecordingTracker
    sequence: int = 0

    @classmethod
    def of(cls, name: str, calibration: SensorCalibration, pitch_px: float) -> Perceiver:
        tracker = RecordingTracker(name, pitch_px)
        return cls(name, TactilePipeline(calibration, tracker=tracker), tracker)

    def process(self, image: np.ndarray):
        self.sequence += 1
        frame = self.pipeline.process(image, self.sequence / 30.0, self.sequence, FINGER)
        return frame, self.tracker.last


# --------------------------------------------------------------------------- scoring
@dataclass
class IndexTally:
    exact: int = 0
    tie: int = 0
    frames: int = 0
    unreliable: int = 0

    def merge(self, other: IndexTally) -> None:
        self.exact += other.exact
        self.tie += other.tie
        self.frames += other.frames
        self.unreliable += other.unreliable

    @property
    def rate(self) -> float:
        return self.exact / max(self.frames, 1)


@dataclass
class PressTally:
    depth_sq: list[np.ndarray] = field(default_factory=list)
    sight_sq: list[np.ndarray] = field(default_factory=list)
    frame_rmse_um: list[float] = field(default_factory=list)
    press_mm: list[float] = field(default_factory=list)
    gain: list[float] = field(default_factory=list)  # least-squares seen / true depth
    centroid_mm: list[np.ndarray] = field(default_factory=list)  # signed (along, around)
    sight_centroid_mm: list[np.ndarray] = field(default_factory=list)  # vs the seen one
    missed: int = 0
    frames: int = 0

    def depth_rmse_um(self, which: str = "depth", keep: np.ndarray | None = None) -> float:
        parts = self.depth_sq if which == "depth" else self.sight_sq
        if keep is not None:
            parts = [p for p, k in zip(parts, keep, strict=True) if k]
        values = np.concatenate(parts) if parts else np.zeros(0)
        return float(1e3 * np.sqrt(values.mean())) if len(values) else math.nan


def reference_truth(table, origin_rad: float) -> tuple[np.ndarray, float]:
    return origin_rad + table.angle_rad, table.rows_per_turn_px / (2 * math.pi)


def score_index(tally: IndexTally, frame, angle_rad, ref_angles, rows_per_rad) -> None:
    delta = (angle_rad - ref_angles + math.pi) % (2 * math.pi) - math.pi
    distance_px = np.abs(delta) * rows_per_rad
    nearest = int(np.argmin(distance_px))
    tally.frames += 1
    tally.exact += frame.reference_index == nearest
    tally.tie += distance_px[frame.reference_index] - distance_px[nearest] <= TIE_PX
    tally.unreliable += bool(frame.quality.low_encoder_confidence)


def score_markers(tally: Tally, truth: Truth, scene: Scene, record) -> None:
    reference, current, result = record.reference_xy, record.current_xy, record.result
    if len(reference) == 0:
        return
    printed, now, true_disp = truth.true_markers(reference, scene)
    partner = np.full(len(reference), -1)
    if len(current):
        dist, nearest = cKDTree(current).query(now, distance_upper_bound=PARTNER_GATE_PX)
        found = printed & np.isfinite(dist)
        partner[found] = nearest[found]
    true_disp = np.where(partner[:, None] >= 0, true_disp, 0.0)
    tally.add(result.match, partner, result.displacement_px, true_disp)


def score_press(tally: PressTally, truth: Truth, scene: Scene, frame) -> None:
    u0, v0, press = scene.ball
    contact = truth.contact_pixels(u0, v0, press)
    true_mm = truth.depth_mm_on_pixels(scene.depth_m)
    sight_mm = truth.line_of_sight_depth_mm(scene.depth_m)
    seen = np.asarray(frame.depth_mm, float)
    error = seen[contact] - true_mm[contact]
    tally.frames += 1
    tally.depth_sq.append(error**2)
    tally.sight_sq.append((seen[contact] - sight_mm[contact]) ** 2)
    tally.frame_rmse_um.append(float(1e3 * np.sqrt(np.mean(error**2))))
    t = true_mm[contact]
    tally.gain.append(float(seen[contact] @ t / (t @ t)))
    tally.press_mm.append(press * 1e3)
    if not frame.contact:
        tally.missed += 1
        return
    u_s, v_s = frame.contact_centroid_uv
    tally.centroid_mm.append(truth.surface_error_mm(u_s, v_s, *truth.centroid_uv(true_mm, contact)))
    sight = sight_mm > DEFAULT_CONTACT_DEPTH_MM
    if sight.any():
        u_l, v_l = truth.centroid_uv(sight_mm, sight)
        tally.sight_centroid_mm.append(truth.surface_error_mm(u_s, v_s, u_l, v_l))


# --------------------------------------------------------------------------- the runs
def table_origin(perceiver: Perceiver, truth: Truth, rng) -> tuple[float, np.ndarray]:
    """The true HAL angle of the table's reference 0, from no-contact frames at known
    angles (circular median); and each frame's estimate's deviation from it (rad)."""
    table = perceiver.pipeline.calibration.reference
    estimates = []
    for angle in rng.uniform(0, 2 * math.pi, ORIGIN_FRAMES):
        unwarped = perceiver.pipeline.unwarper(truth.render(Scene(float(angle)), rng))
        match = table.lookup(unwarped)
        estimates.append(angle - table.match_angle_rad(match))
    estimates = np.asarray(estimates)
    first = estimates[0]
    spread = (estimates - first + math.pi) % (2 * math.pi) - math.pi
    origin = first + float(np.median(spread))
    deviation = (estimates - origin + math.pi) % (2 * math.pi) - math.pi
    return origin % (2 * math.pi), deviation


def run_no_contact(perceivers, truth, n, rng, index, ref):
    false_contacts = dict.fromkeys(TRACKERS, 0)
    for angle in rng.uniform(0, 2 * math.pi, n):
        scene = Scene(float(angle))
        image = truth.render(scene, rng)
        for p in perceivers:
            frame, _ = p.process(image)
            score_index(index[p.name], frame, scene.angle_rad, *ref)
            false_contacts[p.name] += bool(frame.contact)
    return false_contacts


def run_presses(perceivers, truth, presses_m, place, rng, index, ref) -> dict[str, PressTally]:
    """Ball presses of the given depths, in random order, each at `place(press, rng)`."""
    tallies = {name: PressTally() for name in TRACKERS}
    for press in rng.permutation(np.asarray(presses_m, float)):
        u0, v0 = place(float(press), rng)
        scene = Scene(float(rng.uniform(0, 2 * math.pi)), ball=(u0, v0, float(press)))
        scene.depth_m = truth.ball_depth(u0, v0, float(press))
        image = truth.render(scene, rng)
        for p in perceivers:
            frame, _ = p.process(image)
            score_index(index[p.name], frame, scene.angle_rad, *ref)
            score_press(tallies[p.name], truth, scene, frame)
    return tallies


def calibrated_place(truth: Truth):
    """Where `trrg-calibrate photometric` presses its ball on the simulator (the scene's
    along and height ranges), as (u0, v0)."""

    def place(press_m: float, rng: np.random.Generator) -> tuple[float, float]:
        along = rng.uniform(*CALIB_BALL_ALONG_RANGE_M)
        height = rng.uniform(*CALIB_BALL_HEIGHT_RANGE_M)
        return along / truth.roller.r0_m, height / truth.roller.mid_radius_m

    return place


def rolling_scenes(truth: Truth, kind: RollCase, speed_px: float, n_frames: int, rng):
    """The scenes of one rolling sequence: the roller turning `speed_px` rows a frame, the
    contact (if any) fixed on the stator side, its shear swinging."""
    step = speed_px / truth.rows_per_rad
    angle0 = rng.uniform(0, 2 * math.pi)
    direction = rng.normal(size=2)
    direction /= np.linalg.norm(direction)
    phase = rng.uniform(0, 2 * math.pi)
    u0, v0 = truth.place_ball(max(kind.press_m, ROLL_PRESS_M), rng)
    depth = truth.ball_depth(u0, v0, kind.press_m) if kind.press_m > 0 else None
    for t in range(n_frames):
        vector = kind.shear_m * math.sin(2 * math.pi * t / SWING_PERIOD + phase) * direction
        scene = Scene(float(angle0 + step * t))
        if kind.shear == "bump":
            scene.shear_m = truth.shear_bump(u0, v0, vector)
        elif kind.shear == "uniform":
            scene.shear_m = truth.shear_uniform(vector)
        elif kind.shear == "falloff":
            scene.shear_m = truth.shear_falloff(depth, vector)
        if depth is not None:
            scene.depth_m, scene.ball = depth, (u0, v0, kind.press_m)
        yield scene


def run_rolling(perceivers, truth, sequences, speeds, n_frames, seed, index, ref, untouched=None):
    """Marker tallies per (sequence, speed); `untouched` (if given) counts, per tracker, the
    frames of the sequences with nothing touching (no press, no shear) and those of them
    with a contact reported (false positives), under "frames" and "contact"."""
    table = {}
    for k, (name, kind) in enumerate(sequences.items()):
        for m, speed in enumerate(speeds):
            rng = np.random.default_rng([seed, 7, sum(map(ord, name)), k, m])
            row = {n: Tally() for n in TRACKERS}
            for scene in rolling_scenes(truth, kind, speed, n_frames, rng):
                image = truth.render(scene, rng)
                for p in perceivers:
                    frame, record = p.process(image)
                    score_index(index[p.name], frame, scene.angle_rad, *ref)
                    score_markers(row[p.name], truth, scene, record)
                    if untouched is not None and kind.shear == "none" and kind.press_m == 0:
                        untouched[p.name]["frames"] += 1
                        untouched[p.name]["contact"] += bool(frame.contact)
            table[(name, speed)] = row
    return table


# --------------------------------------------------------------------------- report
def report_markers(table) -> dict[str, Tally]:
    print(
        f"  {'sequence':34} {'v px/fr':>7}  {'mismatch %':^15}  {'RMSE px, right':^15}"
        f"  {'RMSE px, all':^15}"
    )
    print(f"  {'':34} {'':7}  " + "  ".join(f"{'RO':>7}{'NN':>8}" for _ in range(3)))
    overall = {name: Tally() for name in TRACKERS}
    for (sequence, speed), row in table.items():
        ro, nn = row["RO"], row["NN"]
        print(
            f"  {sequence:34} {speed:7.1f}  {100 * ro.mismatch:7.2f}{100 * nn.mismatch:8.2f}"
            f"  {ro.rmse('right'):7.3f}{nn.rmse('right'):8.3f}"
            f"  {ro.rmse('all'):7.3f}{nn.rmse('all'):8.3f}"
        )
        for name in TRACKERS:
            overall[name].merge(row[name])
    ro, nn = overall["RO"], overall["NN"]
    print(
        f"  {'all':34} {'':7}  {100 * ro.mismatch:7.2f}{100 * nn.mismatch:8.2f}"
        f"  {ro.rmse('right'):7.3f}{nn.rmse('right'):8.3f}"
        f"  {ro.rmse('all'):7.3f}{nn.rmse('all'):8.3f}"
    )
    print(f"  ({ro.total} reference markers scored per tracker)")
    return overall


def report_presses(tallies: dict[str, PressTally], edges_mm: np.ndarray) -> None:
    print(
        f"  {'press mm':11} {'frames':>6}  {'depth RMSE um':^15}  {'line of sight um':^16}"
        f"  {'depth gain':^10}"
    )
    print(f"  {'':11} {'':6}  {'RO':>7}{'NN':>8}  {'RO':>7}{'NN':>9}  {'RO p50':>10}")
    ro, nn = tallies["RO"], tallies["NN"]
    for a, b in zip(edges_mm[:-1], edges_mm[1:], strict=True):
        press = np.asarray(ro.press_mm)
        keep = (press >= a - 1e-9) & (press <= b + 1e-9)
        gain = np.asarray(ro.gain)[keep]
        print(
            f"  {a:.2f}-{b:.2f}   {int(keep.sum()):6d}"
            f"  {ro.depth_rmse_um('depth', keep):7.1f}{nn.depth_rmse_um('depth', keep):8.1f}"
            f"  {ro.depth_rmse_um('sight', keep):7.1f}{nn.depth_rmse_um('sight', keep):9.1f}"
            f"  {np.median(gain) if len(gain) else math.nan:10.2f}"
        )
    print(
        f"  {'all':11} {ro.frames:6d}  {ro.depth_rmse_um():7.1f}{nn.depth_rmse_um():8.1f}"
        f"  {ro.depth_rmse_um('sight'):7.1f}{nn.depth_rmse_um('sight'):9.1f}"
        f"  {np.median(ro.gain):10.2f}"
    )
    rmse = np.asarray(ro.frame_rmse_um)
    gain = np.asarray(ro.gain)
    print(
        f"  per frame (RO): depth RMSE median {np.median(rmse):.1f} um, p90"
        f" {np.percentile(rmse, 90):.1f}, max {rmse.max():.1f}; gain p10-p90"
        f" {np.percentile(gain, 10):.2f}-{np.percentile(gain, 90):.2f}"
    )
    for name, t in tallies.items():
        errors = np.asarray(t.centroid_mm).reshape(-1, 2)
        norm = np.linalg.norm(errors, axis=1)
        if len(norm) == 0:
            print(f"  {name} centroid: no contact found in any press")
            continue
        print(
            f"  {name} centroid error mm: RMS {np.sqrt(np.mean(norm**2)):.3f}, median"
            f" {np.median(norm):.3f}, p95 {np.percentile(norm, 95):.3f}, max {norm.max():.3f};"
            f" mean (along, around) ({errors[:, 0].mean():+.3f}, {errors[:, 1].mean():+.3f});"
            f" contact found {t.frames - t.missed}/{t.frames}"
        )
    sight = np.asarray(tallies["RO"].sight_centroid_mm).reshape(-1, 2)
    if len(sight):
        norm = np.linalg.norm(sight, axis=1)
        print(
            f"  RO centroid vs the line-of-sight depth's centroid: RMS"
            f" {np.sqrt(np.mean(norm**2)):.3f} mm, mean (along, around)"
            f" ({sight[:, 0].mean():+.3f}, {sight[:, 1].mean():+.3f})"
        )


def verdict_line(label: str, values: dict[str, float], target: float, better: str, unit: str):
    ro, nn = values["RO"], values["NN"]
    ok = ro <= target if better == "lower" else ro >= target
    sign = "<=" if better == "lower" else ">="
    if better == "lower":
        how = f"{ro / target:.2f}x the limit"
    else:
        margin = ro - target
        how = f"{abs(margin) * 100:.2f} points {'above' if margin >= 0 else 'below'} the target"
    scale, fmt = (100.0, ".3f") if unit == "%" else (1.0, ".3f" if unit != "um" else ".1f")
    print(
        f"  {label:34} RO {ro * scale:{fmt}} {unit}  [NN {nn * scale:{fmt}} {unit}]"
        f"  target {sign} {target * scale:g} {unit}: {VERDICT[bool(ok)]} ({how})"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presses", type=int, default=120, help="ball-press frames")
    parser.add_argument("--roll-frames", type=int, default=16, help="frames per rolling row")
    parser.add_argument("--no-contact", type=int, default=60, help="no-contact frames")
    parser.add_argument("--shallow", type=int, default=24, help="shallow diagnostic presses")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--calibration-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    if min(args.presses, args.roll_frames) < 1 or min(args.no_contact, args.shallow) < 0:
        parser.error("--presses and --roll-frames must be >= 1, --no-contact and --shallow >= 0")
    pinned = single_core.pin_to_one_core()
    start = time.perf_counter()
    print("Perception accuracy: the full pipeline on simulator ground truth, RO vs NN")
    for line in machine_facts(pinned):
        print(line)
    calibration, how = load_calibration(calibration_root(args.calibration_dir))
    print(f"  calibration: {how}")
    truth = Truth(shared_renderer(), TactilePipeline(calibration))
    perceivers = [Perceiver.of(name, calibration, truth.pitch_px) for name in TRACKERS]
    table = calibration.reference
    origin, deviation = table_origin(perceivers[0], truth, np.random.default_rng([args.seed, 1]))
    ref = reference_truth(table, origin)
    dev_px = np.abs(deviation) * ref[1]
    print(
        f"  reference table: {len(table)} references, step {table.row_step_px:.2f} px, turn"
        f" {table.rows_per_turn_px:.1f} px (layout {2 * math.pi * truth.rows_per_rad:.1f});"
        f" origin {math.degrees(origin):.3f} deg from {ORIGIN_FRAMES} frames, their spread"
        f" p50 {np.median(dev_px):.3f} max {dev_px.max():.3f} px"
    )
    print(
        f"  frames: {args.no_contact} no contact, {args.presses} ball presses"
        f" {PRESS_RANGE_M[0] * 1e3:g}-{PRESS_RANGE_M[1] * 1e3:g} mm, {args.shallow} shallow,"
        f" rolling {len(SEQUENCES)} x {len(SPEEDS_PX)} x {args.roll_frames} (+ stress"
        f" {len(STRESS)} x {len(STRESS_SPEEDS_PX)} x {args.roll_frames}); grid {GRID_SHAPE},"
        f" ball radius {BALL_RADIUS_M * 1e3:g} mm, NN gate {truth.pitch_px / 2:g} px\n"
    )
    sections = {key: {n: IndexTally() for n in TRACKERS} for key in SECTIONS}
    false_contacts = run_no_contact(
        perceivers,
        truth,
        args.no_contact,
        np.random.default_rng([args.seed, 2]),
        sections["no contact"],
        ref,
    )
    presses = run_presses(
        perceivers,
        truth,
        np.linspace(*PRESS_RANGE_M, args.presses),
        truth.place_ball,
        np.random.default_rng([args.seed, 3]),
        sections["ball presses"],
        ref,
    )
    shallow = None
    if args.shallow:
        shallow = run_presses(
            perceivers,
            truth,
            np.linspace(*SHALLOW_RANGE_M, args.shallow),
            calibrated_place(truth),
            np.random.default_rng([args.seed, 4]),
            sections["shallow presses"],
            ref,
        )
    untouched = {n: {"frames": 0, "contact": 0} for n in TRACKERS}
    rolling = run_rolling(
        perceivers,
        truth,
        SEQUENCES,
        SPEEDS_PX,
        args.roll_frames,
        args.seed,
        sections["rolling"],
        ref,
        untouched,
    )
    stress = run_rolling(
        perceivers,
        truth,
        STRESS,
        STRESS_SPEEDS_PX,
        args.roll_frames,
        args.seed,
        sections["rolling, stress"],
        ref,
    )
    index = {n: IndexTally() for n in TRACKERS}
    for tallies in sections.values():
        for n in TRACKERS:
            index[n].merge(tallies[n])

    print("Reference index (exact: the reference nearest the true angle; tie: within 0.1 px)")
    for name, tallies in [*sections.items(), ("all", index)]:
        ro, nn = tallies["RO"], tallies["NN"]
        if ro.frames == 0:
            continue
        print(
            f"  {name:16} {ro.frames:4d} frames  exact RO {ro.rate:7.2%} NN {nn.rate:7.2%}"
            f"  tie RO {ro.tie / ro.frames:7.2%}  low confidence RO {ro.unreliable}"
        )
    if args.no_contact:
        print(
            f"  contact reported on the no-contact frames: RO {false_contacts['RO']}"
            f" NN {false_contacts['NN']} of {args.no_contact}"
        )
    print(
        f"  contact reported on the rolling frames with nothing touching: RO"
        f" {untouched['RO']['contact']} NN {untouched['NN']['contact']} of"
        f" {untouched['RO']['frames']}"
    )
    print(
        f"\nBall presses {PRESS_RANGE_M[0] * 1e3:g}-{PRESS_RANGE_M[1] * 1e3:g} mm anywhere on"
        " the gel: depth in the true contact (gain: least-squares seen / true), centroid"
    )
    report_presses(presses, np.linspace(*(1e3 * np.asarray(PRESS_RANGE_M)), 4))
    if shallow is not None:
        print(
            f"\nDiagnostic, not scored: presses {SHALLOW_RANGE_M[0] * 1e3:g}-"
            f"{SHALLOW_RANGE_M[1] * 1e3:g} mm where the photometric calibration pressed"
            f" (along {CALIB_BALL_ALONG_RANGE_M[1] * 1e3:g} mm and around"
            f" {CALIB_BALL_HEIGHT_RANGE_M[1] * 1e3:g} mm of the patch centre)"
        )
        report_presses(shallow, np.linspace(*(1e3 * np.asarray(SHALLOW_RANGE_M)), 3))
    print("\nMarkers on the rolling sequences (tracked against the looked-up reference)")
    overall = report_markers(rolling)
    print("\nStress, beyond the target conditions (not scored)")
    report_markers(stress)

    print("\nTargets")
    verdict_line(
        "reference index exact", {n: index[n].rate for n in TRACKERS}, TARGET_EXACT, "higher", "%"
    )
    verdict_line(
        "depth RMSE in contact, 0.5-1.5 mm",
        {n: presses[n].depth_rmse_um() for n in TRACKERS},
        TARGET_DEPTH_UM,
        "lower",
        "um",
    )
    centroid = {}
    for n in TRACKERS:
        norm = np.linalg.norm(np.asarray(presses[n].centroid_mm).reshape(-1, 2), axis=1)
        centroid[n] = float(np.sqrt(np.mean(norm**2))) if len(norm) else math.inf
    verdict_line("contact centroid error (RMS)", centroid, TARGET_CENTROID_MM, "lower", "mm")
    verdict_line(
        "marker mismatch, rolling",
        {n: overall[n].mismatch for n in TRACKERS},
        TARGET_MISMATCH,
        "lower",
        "%",
    )
    verdict_line(
        "displacement error (RMSE, right)",
        {n: overall[n].rmse("right") for n in TRACKERS},
        TARGET_DISPLACEMENT_PX,
        "lower",
        "px",
    )
    print(f"  ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
    except Exception:  # report any failure and exit 1
        traceback.print_exc()
        sys.exit(1)
