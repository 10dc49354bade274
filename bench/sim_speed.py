"""Simulator speed: simulated seconds per wall second of the MuJoCo backend, cameras on and off.

For each scene, the same scripted motion runs twice in one process, at 100 Hz ticks with
the runner's loop (read the hand and the arm, read the cameras, write the hand, step):

- **cameras**: both simulated tactile cameras on (`backend.enable_tactile_cameras()`,
  30 Hz each); every tick reads `devices.cameras[f].latest()` for both fingers, so each
  frame is rendered exactly once (the first time it is handed out).
- **no cameras**: the same motion without them.

Scenes:

- `card_deck` (the card-pick scene): reach in at 50 mm/s until the cards' edge is between
  the rollers, pinch it at 4 N, then pull the bottom card out with roller A at 0.5 rad/s
  for `--seconds`.
- `pen`: close both fingers on the pen at 5 N, lift it 20 mm, then spin it with both
  rollers at 2 rad/s for `--seconds`.

The whole motion is timed from the started backend (scene compile and camera set-up are
not), and sim s / wall s is the simulated time it covers over the wall time it took
(`perf_counter`); CPU time (`process_time`) is shown beside it, so a busy core shows up as
the gap. The process pins itself to CPU 0, runs one short warm-up of each, then alternates
the timed runs and reports medians. Targets (issue 17), with both cameras and no
perception: card deck **>= 2x** and pen **>= 3x** real time. Reports; exits 0 whatever
the numbers (1 on an error).

    .venv/bin/python bench/sim_speed.py [--seconds 3] [--repeats 3]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version

import single_core

from trrg_bt.drivers.sim.backend import SimBackend
from trrg_bt.drivers.sim.harness import make_sim
from trrg_bt.drivers.sim.scenes import DECK_APPROACH_M
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.tick_loop import TICK_S
from trrg_bt.hand_model.limits import FINGERS

TARGETS_REALTIME = {"card_deck": 2.0, "pen": 3.0}  # with cameras, simulated s per wall s
SEED = 0
PINCH_FORCE_N = 4.0  # on the deck's edge
WARMUP_S = 0.3  # of the final phase, per scene and mode


class Loop:
    """The runner's tick loop without a tree; counts ticks and distinct frames read."""

    def __init__(self, backend: SimBackend, read_cameras: bool):
        self.backend = backend
        self.cameras = list(backend.devices.cameras.values()) if read_cameras else []
        self.ticks = 0
        self.frames: set[tuple[str, int]] = set()

    def tick(self, duration_s: float) -> None:
        backend = self.backend
        hand, arm = backend.devices.hand, backend.devices.arm
        for _ in range(round(duration_s / TICK_S)):
            hand.read()
            arm.read()
            for camera in self.cameras:
                frame = camera.latest()
                if frame is not None:
                    self.frames.add((camera.finger, frame.sequence))
            hand.write()
            backend.step(TICK_S)
            self.ticks += 1

    def move_by(self, offset_m: tuple[float, float, float], speed_m_s: float) -> None:
        """Move the TCP by `offset_m` and tick until the arm has stopped."""
        arm = self.backend.devices.arm
        pose = arm.read().tcp_pose
        target = tuple(p + o for p, o in zip(pose.position_m, offset_m, strict=True))
        arm.move_linear(Pose(target, pose.rotation_rad), speed_m_s, 1.0)
        self.tick(TICK_S)
        for _ in range(round(10.0 / TICK_S)):
            if not arm.read().moving:
                return
            self.tick(TICK_S)
        raise RuntimeError(f"the arm did not reach {target} within 10 s")


def card_pick(loop: Loop, seconds: float) -> None:
    """Reach the deck's edge, pinch it, drive the bottom card with roller A."""
    hand = loop.backend.devices.hand
    loop.move_by((DECK_APPROACH_M, 0.0, 0.0), speed_m_s=0.05)
    hand.read()
    for finger in FINGERS:
        hand.finger(finger).command_grip(0.0, PINCH_FORCE_N)
    loop.tick(0.4)
    hand.A.command_roller_velocity(0.5)
    loop.tick(seconds)


def pen_spin(loop: Loop, seconds: float) -> None:
    """Grasp the pen at 5 N, lift it 20 mm, spin it with both rollers."""
    hand = loop.backend.devices.hand
    hand.read()
    for finger in FINGERS:
        hand.finger(finger).command_grip(0.0, 5.0)
    loop.tick(0.6)
    loop.move_by((0.0, 0.0, 0.02), speed_m_s=0.1)
    loop.tick(0.1)
    for finger in FINGERS:
        hand.finger(finger).command_roller_velocity(2.0)
    loop.tick(seconds)


SCENES: dict[str, Callable[[Loop, float], None]] = {"card_deck": card_pick, "pen": pen_spin}
MODES = ("cameras", "no cameras")


@dataclass(frozen=True)
class Run:
    sim_s: float
    wall_s: float
    cpu_s: float
    ticks: int
    frames: int

    @property
    def realtime(self) -> float:
        return self.sim_s / self.wall_s

    @property
    def realtime_cpu(self) -> float:
        return self.sim_s / self.cpu_s


def run(scene: str, mode: str, seconds: float) -> Run:
    """One timed run of `scene`'s motion on a fresh backend."""
    backend = make_sim(scene, SEED)
    cameras = mode == "cameras"
    if cameras:
        backend.enable_tactile_cameras()
    loop = Loop(backend, read_cameras=cameras)
    start_s = backend.clock.now_s()
    cpu, wall = time.process_time(), time.perf_counter()
    SCENES[scene](loop, seconds)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return Run(backend.clock.now_s() - start_s, wall, cpu, loop.ticks, len(loop.frames))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=3.0, help="simulated s of the driving phase (3)"
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per row, median (3)")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.repeats < 1:
        parser.error("--seconds must be > 0 and --repeats >= 1")

    pinned = single_core.pin_to_one_core()
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(
        f"{now}; {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()},"
        f" mujoco {version('mujoco')}; {pinned}; load average"
        f" {os.getloadavg()[0]:.2f}; seed {SEED}, 100 Hz ticks, driving phase"
        f" {args.seconds:g} s x {args.repeats} repeats (medians)"
    )
    results: dict[tuple[str, str], list[Run]] = {}
    for scene in SCENES:
        for mode in MODES:
            run(scene, mode, WARMUP_S)
        for _ in range(args.repeats):
            for mode in MODES:
                results.setdefault((scene, mode), []).append(run(scene, mode, args.seconds))

    print()
    header = (
        f"{'scene':<10} {'mode':<11} {'sim s':>6} {'sim s/wall s':>13} {'sim s/CPU s':>12}"
        f" {'frames':>7}  runs (sim s/wall s)"
    )
    print(header)
    print("-" * len(header))
    medians: dict[tuple[str, str], float] = {}
    for (scene, mode), runs in results.items():
        medians[scene, mode] = statistics.median(r.realtime for r in runs)
        spread = ", ".join(f"{r.realtime:.2f}" for r in runs)
        print(
            f"{scene:<10} {mode:<11} {runs[0].sim_s:>6.2f} {medians[scene, mode]:>13.2f}"
            f" {statistics.median(r.realtime_cpu for r in runs):>12.2f}"
            f" {runs[0].frames:>7}  {spread}"
        )
    print()
    for scene in SCENES:
        with_cams, without = medians[scene, "cameras"], medians[scene, "no cameras"]
        print(
            f"{scene}: {with_cams:.2f}x real time with cameras, {without:.2f}x without;"
            f" ratio cameras/no cameras {with_cams / without:.2f}"
        )
    for scene, target in TARGETS_REALTIME.items():
        seen = medians[scene, "cameras"]
        verdict = "PASS" if seen >= target else "FAIL"
        print(f"target ({scene}, cameras) >= {target:g}x real time: {seen:.2f}x {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
