"""Marker tracking: Random Optimization (`trrg_bt.sensors.markers.track`) against the
nearest-neighbour baseline on rolling sequences, and the tracker's speed.

Synthetic sequences of marker detections with known identities: the gel's 26 x 16 marker
grid (2 mm = 16 px pitch at 8 px/mm) seen through a 450 x 260 px unwarped window while the
roller turns by `v` px per frame along the rows (0 to just under half a pitch), so a row of
markers leaves at one edge and enters at the other every 16 / v frames. On top of the roll:

- `shear`: an object's drag, a Gaussian patch (sigma 40 px) of the gel displaced sideways,
  swinging with a 6-frame period (up to 4.5 px between frames);
- `torsion`: the gel turned about the contact point, swinging with an 8-frame period (up
  to 1.5 deg between frames: 6 px at the window's ends);

each detection with 0.1 px RMS noise, 1 % of the markers missed and 1 % spurious
detections per frame. Every frame is matched to the one before (`track(previous, current)`
with its defaults: T = 6 px, K_mismatch = 20, 200 samples, affine motion prior), and by
`track(..., prior="none")` (p_ij centred on the reference position, the paper's form) and
`track_nearest(previous, current, 8 px)` (greedy nearest within half a pitch) for
comparison.

Columns: mismatch rate (reference markers given the wrong partner, a partner where there is
none, or none where there is one); displacement RMSE over the correctly matched markers, and
over every marker with a true partner (wrong matches and filled-in displacements included).

Speed: wall time (`perf_counter`) and CPU time (`process_time`) per `track()` call with 200
samples, arrays in (the whole call: neighbourhoods, prior, sampling, loss), over the frame
pairs of the hardest sequence; also with a prepared `ReferenceMarkers` (one reference frame
matched against many). Single thread (BLAS/OpenMP threads set to 1, process pinned to CPU
0). Targets: mismatch <= 0.5 %, displacement error <= 0.2 px, >= 1,000 calls/s (median).
Reports; exits 0 whatever the numbers (1 on an error).

    .venv/bin/python bench/marker_tracking.py [--frames 20] [--speed-calls 600]
"""

from __future__ import annotations

import os

import single_core  # one thread per library: before numpy is imported

# isort: split

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from importlib.metadata import version  # noqa: E402

import numpy as np  # noqa: E402
from perception_shared import Tally  # noqa: E402  (the perception benches' tally)

from trrg_bt.sensors.markers import reference_markers, track, track_nearest

PITCH_PX = 16.0
WINDOW_PX = (450.0, 260.0)  # width (along the roller), height (around it)
COLUMNS = 26
EDGE_PX = 3.0  # markers closer to the window's edge are not detected
CONTACT_PX = (225.0, 130.0)
NOISE_RMS_PX = 0.1
MISSED = 0.01
SPURIOUS = 0.01
SHEAR_PX, SHEAR_SIGMA_PX, SHEAR_PERIOD = 4.5, 40.0, 6
TORSION_DEG, TORSION_PERIOD = 1.5, 8
SPEEDS_PX = (0.0, 2.0, 4.0, 6.0, 7.0, 7.5)
SEQUENCES = ("roll", "roll + shear", "roll + torsion", "roll + shear + torsion")
NN_GATE_PX = PITCH_PX / 2
TARGET_MISMATCH = 0.005
TARGET_ERROR_PX = 0.2
TARGET_HZ = 1000.0  # issue 17 (500 before)


@dataclass
class Frame:
    xy: np.ndarray  # detections, (n, 2)
    marker: np.ndarray  # the gel marker each detection is, -1 for spurious
    true_xy: np.ndarray  # every gel marker's noise-free position


def gel_lattice(travel_px: float) -> np.ndarray:
    """The markers the window sees over the sequence: 26 columns, enough rows to roll by."""
    rows = int(np.ceil((WINDOW_PX[1] + travel_px) / PITCH_PX)) + 2
    cols, rows = np.meshgrid(np.arange(COLUMNS), np.arange(-1, rows))
    return np.column_stack([cols.ravel(), rows.ravel()]) * PITCH_PX + [25.0, 10.0]


def gel_state(sequence: str, lattice: np.ndarray, t: int, speed: float) -> np.ndarray:
    """Noise-free marker positions at frame t: rolled, then sheared and twisted."""
    xy = lattice - [0.0, speed * t]
    moved = xy.copy()
    if "shear" in sequence:
        swing = SHEAR_PX * np.sin(2 * np.pi * t / SHEAR_PERIOD)
        g = np.exp(-((xy - CONTACT_PX) ** 2).sum(axis=1) / (2 * SHEAR_SIGMA_PX**2))
        moved += swing * g[:, None] * np.array([1.0, 0.3]) / np.hypot(1.0, 0.3)
    if "torsion" in sequence:
        angle = np.radians(TORSION_DEG) * np.sin(2 * np.pi * t / TORSION_PERIOD + 0.5)
        c, s = np.cos(angle), np.sin(angle)
        r = moved - CONTACT_PX
        moved = CONTACT_PX + np.column_stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]])
    return moved


def observe(true_xy: np.ndarray, rng: np.random.Generator) -> Frame:
    """What detection reports: visible markers, noisy, a few missed, a few spurious."""
    w, h = WINDOW_PX
    x, y = true_xy[:, 0], true_xy[:, 1]
    seen = (x > EDGE_PX) & (x < w - EDGE_PX) & (y > EDGE_PX) & (y < h - EDGE_PX)
    seen &= rng.random(len(true_xy)) > MISSED
    marker = np.flatnonzero(seen)
    xy = true_xy[marker] + rng.normal(0.0, NOISE_RMS_PX / np.sqrt(2), (len(marker), 2))
    n_spurious = rng.binomial(len(marker), SPURIOUS)
    spurious = rng.uniform([EDGE_PX, EDGE_PX], [w - EDGE_PX, h - EDGE_PX], (n_spurious, 2))
    order = rng.permutation(len(marker) + n_spurious)
    xy = np.vstack([xy, spurious])[order]
    marker = np.concatenate([marker, np.full(n_spurious, -1)])[order]
    return Frame(xy, marker, true_xy)


def sequence_frames(sequence: str, speed: float, n_frames: int, seed: int) -> list[Frame]:
    rng = np.random.default_rng(seed)
    lattice = gel_lattice(speed * n_frames)
    return [observe(gel_state(sequence, lattice, t, speed), rng) for t in range(n_frames + 1)]


def truth_of(previous: Frame, current: Frame):
    """The true partner (index into current) of each previous detection, and its true
    displacement (for spurious ones: none, and 0)."""
    where = np.full(len(current.true_xy), -1)
    real = current.marker >= 0
    where[current.marker[real]] = np.flatnonzero(real)
    truth = np.where(previous.marker >= 0, where[np.maximum(previous.marker, 0)], -1)
    moved = current.true_xy - previous.true_xy
    true_disp = np.where(previous.marker[:, None] >= 0, moved[np.maximum(previous.marker, 0)], 0)
    return truth, true_disp


MATCHERS: dict[str, Callable] = {
    "RO": lambda ref, cur, seed: track(ref, cur, seed=seed),
    "RO paper": lambda ref, cur, seed: track(ref, cur, seed=seed, prior="none"),
    "NN": lambda ref, cur, seed: track_nearest(ref, cur, NN_GATE_PX),
}


def accuracy(n_frames: int) -> dict[tuple[str, float], dict[str, Tally]]:
    table = {}
    for k, sequence in enumerate(SEQUENCES):
        for m, speed in enumerate(SPEEDS_PX):
            frames = sequence_frames(sequence, speed, n_frames, seed=100 * k + m)
            row = {name: Tally() for name in MATCHERS}
            for t in range(1, len(frames)):
                previous, current = frames[t - 1], frames[t]
                truth, true_disp = truth_of(previous, current)
                for name, matcher in MATCHERS.items():
                    result = matcher(previous.xy, current.xy, t)
                    row[name].add(result.match, truth, result.displacement_px, true_disp)
            table[(sequence, speed)] = row
    return table


def speed(n_calls: int) -> dict[str, np.ndarray]:
    """Per-call wall and CPU times (s) of `track`, arrays in and with a prepared reference."""
    pairs = []
    for m, v in enumerate(SPEEDS_PX):
        frames = sequence_frames(SEQUENCES[-1], v, 12, seed=900 + m)
        pairs += [(frames[t - 1].xy, frames[t].xy) for t in range(1, len(frames))]
    prepared = [(reference_markers(ref), cur) for ref, cur in pairs]
    for ref, cur in pairs[:20]:  # warm-up
        track(ref, cur)
    times: dict[str, list[tuple[float, float]]] = {"arrays": [], "prepared": []}
    for call in range(n_calls):
        for key, inputs in (("arrays", pairs), ("prepared", prepared)):
            ref, cur = inputs[call % len(inputs)]
            wall, cpu = time.perf_counter(), time.process_time()
            track(ref, cur, seed=call)
            times[key].append((time.perf_counter() - wall, time.process_time() - cpu))
    sizes = np.array([len(ref) for ref, _ in pairs])
    print(
        f"  speed: {n_calls} calls each way over {len(pairs)} frame pairs of"
        f" '{SEQUENCES[-1]}' (all speeds), {sizes.min()}-{sizes.max()} reference markers"
    )
    return {key: np.array(value) for key, value in times.items()}


def report_accuracy(table) -> dict[str, Tally]:
    names = list(MATCHERS)
    print(
        f"  {'sequence':24} {'v px/fr':>7}  {'mismatch %':^26}  {'RMSE px, right':^15}"
        f"  {'RMSE px, all':^15}"
    )
    print(
        f"  {'':24} {'':7}  "
        + " ".join(f"{n:>8}" for n in names)
        + "  "
        + "  ".join(f"{'RO':>7}{'NN':>8}" for _ in range(2))
    )
    overall = {name: Tally() for name in names}
    for (sequence, speed_px), row in table.items():
        rates = " ".join(f"{100 * row[n].mismatch:8.2f}" for n in names)
        right = f"{row['RO'].rmse('right'):7.3f}{row['NN'].rmse('right'):8.3f}"
        every = f"{row['RO'].rmse('all'):7.3f}{row['NN'].rmse('all'):8.3f}"
        print(f"  {sequence:24} {speed_px:7.1f}  {rates}  {right}  {every}")
        for name in names:
            overall[name].merge(row[name])
    rates = " ".join(f"{100 * overall[n].mismatch:8.2f}" for n in names)
    right = f"{overall['RO'].rmse('right'):7.3f}{overall['NN'].rmse('right'):8.3f}"
    every = f"{overall['RO'].rmse('all'):7.3f}{overall['NN'].rmse('all'):8.3f}"
    print(f"  {'all':24} {'':7}  {rates}  {right}  {every}")
    print(f"  ({overall['RO'].total} reference markers matched by each)\n")
    return overall


def report_speed(times) -> float:
    print(f"  {'track(), 200 samples':24} {'p50 ms':>8} {'p99 ms':>8} {'calls/s':>9}  CPU p50 ms")
    rate = 0.0
    for key, label in (("arrays", "arrays in"), ("prepared", "prepared reference")):
        wall, cpu = times[key][:, 0], times[key][:, 1]
        p50, p99 = np.percentile(wall, 50), np.percentile(wall, 99)
        print(
            f"  {label:24} {p50 * 1e3:8.3f} {p99 * 1e3:8.3f} {1 / p50:9.0f}"
            f"  {np.percentile(cpu, 50) * 1e3:9.3f}"
        )
        if key == "arrays":
            rate = 1 / p50
            busy = np.median(wall) / max(np.median(cpu), 1e-12)
    if busy > 1.05:
        print(
            f"  warning: wall time exceeds CPU time by {(busy - 1) * 100:.0f}%: other processes"
            " shared the core"
        )
    return rate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20, help="frame pairs per table row")
    parser.add_argument("--speed-calls", type=int, default=600, help="timed calls each way")
    args = parser.parse_args(argv)
    if min(args.frames, args.speed_calls) < 1:
        parser.error("--frames and --speed-calls must be at least 1")
    pinned = single_core.pin_to_one_core()
    start = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print("Marker tracking: Random Optimization (RO) vs nearest neighbour (NN)")
    print(
        f"  {datetime.date.today()}, Python {platform.python_version()}, numpy"
        f" {version('numpy')}, scipy {version('scipy')}, {platform.machine()},"
        f" {os.cpu_count()} CPUs, {pinned}, load average {load:.2f}"
    )
    print(
        f"  {COLUMNS} x 16 markers, pitch {PITCH_PX:g} px, window {WINDOW_PX[0]:g} x"
        f" {WINDOW_PX[1]:g} px, noise {NOISE_RMS_PX} px RMS, {MISSED:.0%} missed,"
        f" {SPURIOUS:.0%} spurious; {args.frames} frame pairs a row; 'RO paper' = prior='none',"
        f" NN gate {NN_GATE_PX:g} px\n"
    )
    overall = report_accuracy(accuracy(args.frames))
    rate = report_speed(speed(args.speed_calls))

    verdict = {True: "PASS", False: "FAIL"}
    mismatch, error = overall["RO"].mismatch, overall["RO"].rmse("right")
    print(
        f"\n  RO mismatch {100 * mismatch:.3f} % (target <= {100 * TARGET_MISMATCH:g} %)"
        f"  {verdict[mismatch <= TARGET_MISMATCH]}   [NN {100 * overall['NN'].mismatch:.2f} %]"
    )
    print(
        f"  RO displacement error {error:.3f} px RMS over correct matches (target <="
        f" {TARGET_ERROR_PX:g} px)  {verdict[error <= TARGET_ERROR_PX]}"
    )
    print(
        f"  RO speed {rate:.0f} calls/s, median (target >= {TARGET_HZ:g})"
        f"  {verdict[rate >= TARGET_HZ]}"
    )
    print(f"  ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
