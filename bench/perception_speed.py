"""Perception speed: the full tactile pipeline from a raw 640 x 480 frame to a TactileFrame on
one core, per stage and in total; the marker tracker alone; memory over many frames.

Calibration and ground truth as in `perception_accuracy.py` (both from `perception_shared.py`:
the product's `calibrate` on the simulator's scenes, cached in `$TRRG_BT_CALIBRATION_DIR` or
`~/.cache/trrg-bt/bench-calibration`). A pool of 60 raw frames is rendered once by the
simulator's `GelRenderer` over one full turn of the roller (6 deg a frame, so the pool
repeats seamlessly and every frame is at another angle):
20 with nothing in contact, 20 with a 4 mm ball pressed 0.5-1.5 mm, 20 with a 1 mm press and
the simulator's shear falloff swinging by up to 0.45 mm. One `TactilePipeline` (finger A)
processes the pool once to warm up, then `--frames` frames cycling through it, in order, as
a stream (each frame's lookup starts from the last one's reference).

- Speed: wall time (`perf_counter`) of each `process` call and each stage's time from
  `TactilePipeline.times.seconds` after it, over the frames before the memory mark (below;
  tracemalloc slows numpy's allocations, so later frames are not timed); p50, p99, mean;
  frames/s = frames / their summed wall time. CPU time (`process_time`) beside it shows
  whether the core was shared.
- Tracker alone: `markers.track` with 200 samples and the pipeline's threshold on the
  pipeline's own (reference, current) markers of the pool's frames, as it passes them to
  the tracker (taken from that call), `--track-calls` calls.
- Memory: VmRSS (/proc/self/status) at the mark (frame 1,000, or half of `--frames` if that
  is fewer than 2,000) and after the last frame (both after `gc.collect()`), net of
  tracemalloc's own bookkeeping; the process's peak RSS (`getrusage`); and how much more
  tracemalloc (started at the mark) holds after the last frame than one pool cycle after the
  mark (so the state each frame replaces, the last frame's images, is in both), with the
  three allocation sites that grew most.

Targets: >= 100 frames/s per sensor; tracker >= 500 calls/s (median); memory growth < 5 MB
over the run (RSS net and traced). Single thread (BLAS/OpenMP/OpenCV), pinned to CPU 0.
Reports; exits 0 whatever the numbers (1 on an error). About 8 minutes with the defaults.

    .venv/bin/python bench/perception_speed.py [--frames 10000] [--track-calls 600]
        [--seed 0] [--calibration-dir DIR]
"""

# ruff: noqa: E402  (one BLAS/OpenMP thread must be asked for before numpy is imported)
from __future__ import annotations

import single_core  # one thread per library: before numpy is imported

# isort: split

import argparse
import gc
import math
import resource
import sys
import time
import traceback
import tracemalloc
from pathlib import Path

import cv2
import numpy as np
from perception_shared import (  # the calibration, ground truth and header the benches share
    FINGER,
    ROLL_PRESS_M,
    Scene,
    Truth,
    calibration_root,
    load_calibration,
    machine_facts,
)

from trrg_bt.drivers.sim.tactile.camera import shared_renderer
from trrg_bt.sensors import markers
from trrg_bt.sensors.pipeline import STAGES, TactilePipeline

cv2.setNumThreads(1)

POOL_PER_KIND = 20
PRESS_RANGE_M = (0.0005, 0.0015)
SHEAR_M = 0.00045
FRAME_RATE_HZ = 30.0
MEMORY_MARK = 1000
TRACK_SAMPLES = 200
TARGET_HZ = 100.0
TARGET_TRACK_HZ = 500.0
TARGET_GROWTH_MB = 5.0
VERDICT = {True: "PASS", False: "FAIL"}


def frame_pool(truth: Truth, seed: int) -> tuple[list[np.ndarray], list[str]]:
    """60 raw frames over one turn: no contact, ball presses, a press with swinging shear."""
    rng = np.random.default_rng([seed, 11])
    count = 3 * POOL_PER_KIND
    angle0 = rng.uniform(0, 2 * math.pi)
    step = 2 * math.pi / count
    press_place = truth.place_ball(PRESS_RANGE_M[1], rng)
    shear_place = truth.place_ball(ROLL_PRESS_M, rng)
    shear_depth = truth.ball_depth(*shear_place, ROLL_PRESS_M)
    direction = rng.normal(size=2)
    direction /= np.linalg.norm(direction)
    images, kinds = [], []
    for k in range(count):
        scene = Scene(float(angle0 + k * step))
        phase, j = divmod(k, POOL_PER_KIND)
        if phase == 1:
            press = PRESS_RANGE_M[0] + (PRESS_RANGE_M[1] - PRESS_RANGE_M[0]) * j / (
                POOL_PER_KIND - 1
            )
            scene.depth_m = truth.ball_depth(*press_place, press)
        elif phase == 2:
            scene.depth_m = shear_depth
            swing = SHEAR_M * math.sin(2 * math.pi * j / 6)
            scene.shear_m = truth.shear_falloff(shear_depth, swing * direction)
        images.append(truth.render(scene, rng))
        kinds.append(("no contact", "press", "press + shear")[phase])
    return images, kinds


def vm_rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def percentiles_ms(values) -> tuple[float, float, float]:
    ms = 1e3 * np.asarray(values, float)
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 99)), float(ms.mean())


def run_stream(
    pipeline: TactilePipeline,
    pool: list[np.ndarray],
    n_frames: int,
    mark: int,
    first_sequence: int = 0,
):
    """Process n_frames from the pool; timings of the frames before `mark`; memory."""
    wall, cpu = [], []
    stages = {s: [] for s in STAGES}
    memory = {}
    contacts = 0
    sequence = first_sequence
    # tracemalloc's baseline: one pool cycle after it starts, so the state each frame
    # replaces (the last frame's images, caches) is in both the baseline and the end
    settle = mark + len(pool) if n_frames - mark >= 2 * len(pool) else mark
    for i in range(n_frames):
        if i == mark:
            gc.collect()
            memory["rss_mark_mb"] = vm_rss_mb()
            tracemalloc.start()
            memory["mark_s"] = time.perf_counter()
        if i == settle:
            gc.collect()
            memory["traced_mark_b"] = tracemalloc.get_traced_memory()[0]
            memory["own_mark_b"] = tracemalloc.get_tracemalloc_memory()
            memory["snapshot"] = tracemalloc.take_snapshot()
            memory["settle"] = settle
        image = pool[i % len(pool)]
        t0, c0 = time.perf_counter(), time.process_time()
        frame = pipeline.process(image, sequence / FRAME_RATE_HZ, sequence, "A")
        t1, c1 = time.perf_counter(), time.process_time()
        contacts += frame.contact
        sequence += 1
        if i < mark:
            wall.append(t1 - t0)
            cpu.append(c1 - c0)
            for s in STAGES:
                stages[s].append(pipeline.times.seconds.get(s, math.nan))
    del frame
    if tracemalloc.is_tracing():
        memory["traced_frames"] = n_frames - mark
        memory["traced_s"] = time.perf_counter() - memory.pop("mark_s")
        gc.collect()
        memory["rss_end_mb"] = vm_rss_mb()
        memory["own_end_b"] = tracemalloc.get_tracemalloc_memory()
        memory["traced_end_b"] = tracemalloc.get_traced_memory()[0]
        memory["top"] = tracemalloc.take_snapshot().compare_to(memory.pop("snapshot"), "lineno")
        tracemalloc.stop()
    memory["peak_rss_mb"] = peak_rss_mb()
    return np.asarray(wall), np.asarray(cpu), stages, memory, contacts


def tracker_pairs(calibration, pool: list[np.ndarray]):
    """The (reference, current) markers the pipeline hands its tracker, per pool frame."""
    pairs = []

    def recording_track(reference, current_xy, **settings):
        pairs.append((reference, np.asarray(current_xy, float)))
        return markers.track(reference, current_xy, **settings)

    pipeline = TactilePipeline(calibration, tracker=recording_track)
    for sequence, image in enumerate(pool, start=1):
        pipeline.process(image, sequence / 30.0, sequence, FINGER)
    return pairs


def time_tracker(pairs, threshold_px: float, n_calls: int):
    for k, (reference, current) in enumerate(pairs[:10]):  # warm-up
        markers.track(reference, current, threshold_px=threshold_px, samples=TRACK_SAMPLES, seed=k)
    wall, cpu = [], []
    for call in range(n_calls):
        reference, current = pairs[call % len(pairs)]
        t0, c0 = time.perf_counter(), time.process_time()
        markers.track(
            reference, current, threshold_px=threshold_px, samples=TRACK_SAMPLES, seed=call
        )
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return np.asarray(wall), np.asarray(cpu)


def shared_core_note(wall, cpu) -> str:
    ratio = float(np.median(wall) / max(np.median(cpu), 1e-12))
    if ratio > 1.05:
        return (
            f"  warning: wall time exceeds CPU time by {(ratio - 1) * 100:.0f} %: the core was"
            " shared"
        )
    return f"  wall / CPU time (median) {ratio:.3f}: the core was not noticeably shared"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000, help="frames to process")
    parser.add_argument("--track-calls", type=int, default=600, help="timed tracker calls")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--calibration-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.frames < 2 or args.track_calls < 1:
        parser.error("--frames must be >= 2 and --track-calls >= 1")
    pinned = single_core.pin_to_one_core()
    start = time.perf_counter()
    print("Perception speed: raw 640 x 480 frame -> TactileFrame, one core")
    for line in machine_facts(pinned):
        print(line)
    calibration, how = load_calibration(calibration_root(args.calibration_dir))
    print(f"  calibration: {how}")
    truth = Truth(shared_renderer(), TactilePipeline(calibration))
    pool, kinds = frame_pool(truth, args.seed)
    pipeline = TactilePipeline(calibration)
    for k, image in enumerate(pool):  # warm-up: caches (reference markers), first calls
        pipeline.process(image, k / FRAME_RATE_HZ, k, "A")
    mark = MEMORY_MARK if args.frames >= 2 * MEMORY_MARK else args.frames // 2
    h, w = pool[0].shape[:2]
    print(
        f"  pool: {len(pool)} raw {w} x {h} frames over one turn ({kinds.count('no contact')} no"
        f" contact, {kinds.count('press')} presses {PRESS_RANGE_M[0] * 1e3:g}-"
        f"{PRESS_RANGE_M[1] * 1e3:g} mm, {kinds.count('press + shear')} press + shear), one"
        f" warm-up pass; {args.frames} frames, timed over the first {mark}, memory mark at"
        f" frame {mark}\n"
    )
    wall, cpu, stages, memory, contacts = run_stream(
        pipeline, pool, args.frames, mark, first_sequence=len(pool)
    )

    print(f"Pipeline, per frame ({len(wall)} frames; contact in {contacts} of {args.frames})")
    print(f"  {'stage':12} {'p50 ms':>8} {'p99 ms':>8} {'mean ms':>8}")
    for s in STAGES:
        p50, p99, mean = percentiles_ms(stages[s])
        print(f"  {s:12} {p50:8.2f} {p99:8.2f} {mean:8.2f}")
    p50, p99, mean = percentiles_ms(wall)
    rate = len(wall) / float(wall.sum())
    cpu_p50 = 1e3 * float(np.median(cpu))
    print(f"  {'total':12} {p50:8.2f} {p99:8.2f} {mean:8.2f}   (CPU p50 {cpu_p50:.2f} ms)")
    print(
        f"  frames/s: {rate:.1f} sustained, {1e3 / p50:.1f} at the median, {1e3 / p99:.1f} at p99"
    )
    print(shared_core_note(wall, cpu))

    pairs = tracker_pairs(calibration, pool)
    threshold_px = pipeline.track_threshold_px
    track_wall, track_cpu = time_tracker(pairs, threshold_px, args.track_calls)
    sizes = np.array([[len(r), len(c)] for r, c in pairs])
    given = "arrays" if isinstance(pairs[0][0], np.ndarray) else type(pairs[0][0]).__name__
    t50, t99, _ = percentiles_ms(track_wall)
    track_rate = 1e3 / t50
    print(
        f"\nTracker alone: markers.track, {TRACK_SAMPLES} samples, T {threshold_px:g} px,"
        f" {args.track_calls} calls over the pool's {len(pairs)} (reference, current) pairs"
        f" ({sizes[:, 0].min()}-{sizes[:, 0].max()} reference, {sizes[:, 1].min()}-"
        f"{sizes[:, 1].max()} current markers; the reference as the pipeline passes it:"
        f" {given})"
    )
    print(
        f"  p50 {t50:.2f} ms, p99 {t99:.2f} ms, CPU p50 {1e3 * np.median(track_cpu):.2f} ms:"
        f" {track_rate:.0f} calls/s at the median"
    )
    print(shared_core_note(track_wall, track_cpu))

    growth_rss = growth_traced = math.nan
    print("\nMemory")
    if "rss_end_mb" in memory:
        own_mb = memory["own_end_b"] / 2**20  # all of it: tracing began at the mark
        growth_rss = memory["rss_end_mb"] - memory["rss_mark_mb"] - own_mb
        growth_traced = (memory["traced_end_b"] - memory["traced_mark_b"]) / 2**20
        per_frame = memory["traced_s"] / max(memory["traced_frames"], 1)
        print(
            f"  VmRSS at frame {mark}: {memory['rss_mark_mb']:.1f} MB; after frame {args.frames}:"
            f" {memory['rss_end_mb']:.1f} MB; growth {growth_rss:+.2f} MB net of tracemalloc's"
            f" own {own_mb:.2f} MB; peak RSS {memory['peak_rss_mb']:.1f} MB"
        )
        print(
            f"  tracemalloc (on from frame {mark}, {1e3 * per_frame:.1f} ms a frame with it):"
            f" {growth_traced:+.3f} MB more held after frame {args.frames} than after frame"
            f" {memory['settle']}"
        )
        for stat in memory["top"][:3]:
            print(f"    {stat}")
    else:
        print("  (too few frames for a memory mark)")

    print("\nTargets")
    print(
        f"  pipeline {rate:.1f} frames/s (target >= {TARGET_HZ:g}): {VERDICT[rate >= TARGET_HZ]}"
        f" ({rate / TARGET_HZ:.2f}x the target; {1e3 / TARGET_HZ:.0f} ms budget, {mean:.1f} ms"
        " mean)"
    )
    print(
        f"  tracker {track_rate:.0f} calls/s (target >= {TARGET_TRACK_HZ:g}):"
        f" {VERDICT[track_rate >= TARGET_TRACK_HZ]} ({track_rate / TARGET_TRACK_HZ:.2f}x)"
    )
    if math.isnan(growth_rss):
        memory_verdict = "not measured"
    else:
        memory_ok = max(abs(growth_rss), abs(growth_traced)) < TARGET_GROWTH_MB
        memory_verdict = VERDICT[bool(memory_ok)]
    print(
        f"  memory growth over frames {mark}-{args.frames}: RSS {growth_rss:+.2f} MB, traced"
        f" {growth_traced:+.3f} MB (target < {TARGET_GROWTH_MB:g} MB): {memory_verdict}"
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
