"""Closed-loop speed: whole task trees on the simulator, as `trrg-run` runs them, on one core,
with the time split by where it is spent.

For each tree (`trees/card_pick.yaml` and `trees/pen_rotate.yaml` by default) the script
does what `trrg-run TREE --seed S` does (the plugins, `load_tree`, `make_backend`,
`make_sensors`, `run_tree`: physics, both tactile cameras, the perception pipeline and the
tree at 100 Hz), in one process, twice per repeat:

- **plain**: nothing added; its simulated seconds per wall second is the figure the targets
  are about (real time is the baseline: 1.0 means the run keeps pace with the clock);
- **split**: the same run with timers around the places the time goes, each counting its
  own CPU time (`process_time`: other processes on the core do not inflate it) and only
  its own (a timed call inside another is taken off the outer one):
  `physics` (the MuJoCo steps and the drives, `SimBackend._physics_steps`),
  `contact rays A|B` (what the gel touches at each capture, `SimTactileCamera.measure`),
  `render A|B` (the tactile image, `SimTactileCamera.render`, less its JPEG),
  `jpeg` (the stream's encode and decode, `gel_image.jpeg_round_trip`),
  `perception: <stage>` (each `process` call's CPU time shared out over its stages in the
  proportions of `TactilePipeline.times`, which the pipeline measures by the wall clock),
  `tree tick` (the root's tick: every behaviour's update) and `other` (the runner's loop,
  reading the hand and arm, publishing, the safe stop: the CPU time not in any of these).

Both runs must end the same way with the same ticks (the timers change no result); the
script says so if not. CPU time (`process_time`) beside the wall time shows whether the core
was shared: the run's figure by CPU time is what it reaches with the core to itself. The
process pins itself to CPU 0 (`single_core.py`). Targets from
the issue, plain run, simulated s per wall s: card_pick **>= 1.0**, pen_rotate **>= 1.5**.
Reports; exits 0 whatever the numbers (1 on an error).

    .venv/bin/python bench/closed_loop_speed.py [--tree T ...] [--seed 0] [--repeats 1]
"""

from __future__ import annotations

import argparse
import datetime
import functools
import os
import platform
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

import single_core

from trrg_bt.drivers.sim.backend import SimBackend
from trrg_bt.drivers.sim.tactile import gel_image
from trrg_bt.drivers.sim.tactile.camera import SimTactileCamera
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import (
    load_tree,
    make_backend,
    make_controllers,
    make_sensors,
    node_plugins,
)
from trrg_bt.runtime.runner import RunConfig, run_tree
from trrg_bt.sensors.pipeline import TactilePipeline

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_TREES = ("trees/card_pick.yaml", "trees/pen_rotate.yaml")
TARGETS = {"card_pick": 1.0, "pen_rotate": 1.5}  # simulated s per wall s, plain run


class SectionClock:
    """Exclusive CPU time per named section: a section's time less its timed callees'."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._open: list[list[float]] = []  # per open section: [start, time in callees]

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        entry = [time.process_time(), 0.0]
        self._open.append(entry)
        try:
            yield
        finally:
            self._open.pop()
            elapsed = time.process_time() - entry[0]
            self.seconds[name] += elapsed - entry[1]
            self.calls[name] += 1
            if self._open:
                self._open[-1][1] += elapsed

    def take_from_open(self, name: str, seconds: float) -> None:
        """Book `seconds` of the innermost open section's own time under `name` instead."""
        self.seconds[name] += seconds
        self.calls[name] += 1
        if self._open:
            self._open[-1][1] += seconds


@dataclass
class Outcome:
    status: str
    ticks: int
    sim_s: float
    wall_s: float
    cpu_s: float
    sections: dict[str, float] = field(default_factory=dict)
    calls: dict[str, int] = field(default_factory=dict)

    @property
    def realtime(self) -> float:
        return self.sim_s / self.wall_s

    @property
    def realtime_cpu(self) -> float:
        """The same by CPU time: what the run would reach with the core to itself."""
        return self.sim_s / self.cpu_s


def _timed_method(clock: SectionClock, owner: type, name: str, label: Callable[[object], str]):
    original = getattr(owner, name)

    @functools.wraps(original)
    def timed(self, *args, **kwargs):
        with clock.section(label(self)):
            return original(self, *args, **kwargs)

    setattr(owner, name, timed)
    return lambda: setattr(owner, name, original)


def _timed_pipeline(clock: SectionClock):
    original = TactilePipeline.process

    @functools.wraps(original)
    def timed(self, *args, **kwargs):
        with clock.section("perception: other"):
            started = time.process_time()
            frame = original(self, *args, **kwargs)
            cpu_s = time.process_time() - started
            # the pipeline times its stages by the wall clock: share the call's CPU time out
            # in their proportions
            laps = self.times.seconds
            wall_s = sum(laps.values()) or 1.0
            for stage, seconds in laps.items():
                clock.take_from_open(f"perception: {stage}", cpu_s * seconds / wall_s)
            return frame

    TactilePipeline.process = timed
    return lambda: setattr(TactilePipeline, "process", original)


def _timed_jpeg(clock: SectionClock):
    original = gel_image.jpeg_round_trip

    @functools.wraps(original)
    def timed(*args, **kwargs):
        with clock.section("jpeg"):
            return original(*args, **kwargs)

    gel_image.jpeg_round_trip = timed
    return lambda: setattr(gel_image, "jpeg_round_trip", original)


def _timed_tree(clock: SectionClock, tree) -> None:
    original = tree.root.tick

    def timed():
        with clock.section("tree tick"):
            yield from original()

    tree.root.tick = timed


@contextmanager
def instrumented(clock: SectionClock | None) -> Iterator[None]:
    if clock is None:
        yield
        return
    restores = [
        _timed_method(clock, SimBackend, "_physics_steps", lambda _: "physics"),
        _timed_method(clock, SimTactileCamera, "measure", lambda c: f"contact rays {c.finger}"),
        _timed_method(clock, SimTactileCamera, "render", lambda c: f"render {c.finger}"),
        _timed_jpeg(clock),
        _timed_pipeline(clock),
    ]
    try:
        yield
    finally:
        for restore in reversed(restores):
            restore()


def run_once(plugins, tree_path: Path, seed: int, split: bool) -> Outcome:
    """One run as `trrg-run TREE --backend sim --seed SEED` makes it (the tree's timeout)."""
    tree = load_tree(tree_path, plugins, {})
    backend = make_backend(plugins, "sim", tree.scene, seed, 100.0, None)
    sensors = make_sensors(plugins, backend, tree)
    clock = SectionClock() if split else None
    if clock is not None:
        _timed_tree(clock, tree)
    with instrumented(clock):
        wall_0, cpu_0 = time.perf_counter(), time.process_time()
        result = run_tree(
            tree,
            backend,
            sensors,
            RunConfig(100.0),
            (),
            make_controllers(plugins),
            node_plugins=node_plugins(plugins),
        )
        wall_s, cpu_s = time.perf_counter() - wall_0, time.process_time() - cpu_0
    outcome = Outcome(result.outcome, result.ticks, result.sim_time_s, wall_s, cpu_s)
    if clock is not None:
        outcome.sections = dict(clock.seconds)
        outcome.calls = dict(clock.calls)
        outcome.sections["other"] = cpu_s - sum(clock.seconds.values())
    return outcome


def _section_order(name: str) -> tuple[int, str]:
    groups = ("physics", "contact rays", "render", "jpeg", "perception", "tree tick", "other")
    for index, group in enumerate(groups):
        if name.startswith(group):
            return index, name
    return len(groups), name


def report(name: str, plains: list[Outcome], splits: list[Outcome]) -> None:
    plain = sorted(plains, key=lambda o: o.realtime)[len(plains) // 2]
    split = sorted(splits, key=lambda o: o.wall_s)[len(splits) // 2]
    target = TARGETS.get(name)
    verdict = (
        ""
        if target is None
        else f"; target >= {target}: " + ("PASS" if plain.realtime >= target else "FAIL")
    )
    print(f"\n## {name}: {plain.status}, {plain.ticks} ticks, {plain.sim_s:.2f} s simulated")
    runs = ", ".join(f"{o.realtime:.2f}" for o in plains)
    print(
        f"plain: {plain.wall_s:.2f} s wall ({plain.cpu_s:.2f} s CPU), "
        f"**{plain.realtime:.2f}x** real time (runs: {runs}){verdict}; "
        f"by CPU time {plain.realtime_cpu:.2f}x"
    )
    if (split.status, split.ticks) != (plain.status, plain.ticks):
        print(f"WARNING: the split run ended otherwise: {split.status}, {split.ticks} ticks")
    print(
        f"split: {split.wall_s:.2f} s wall ({split.cpu_s:.2f} s CPU), "
        f"{split.realtime:.2f}x (the timers' own cost is the difference)\n"
    )
    print("| section | CPU s | share | calls | CPU ms per call |")
    print("|---|---:|---:|---:|---:|")
    for section in sorted(split.sections, key=_section_order):
        seconds = split.sections[section]
        calls = split.calls.get(section, 0)
        per_call = f"{1e3 * seconds / calls:.2f}" if calls else ""
        print(
            f"| {section} | {seconds:.2f} | {100 * seconds / split.cpu_s:.1f} % | "
            f"{calls or ''} | {per_call} |"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tree", action="append", help="tree file (repeatable; default: both)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=1, help="plain and split runs per tree")
    args = parser.parse_args(argv)
    pinned = single_core.pin_to_one_core()
    trees = [Path(t) for t in args.tree or [ROOT / t for t in DEFAULT_TREES]]
    plugins = load_plugins()
    print("# Closed-loop speed")
    print(
        f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; "
        f"{platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, mujoco {version('mujoco')}, "
        f"opencv {version('opencv-python-headless')}; {pinned}; seed {args.seed}; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    try:
        for tree_path in trees:
            run_once(plugins, tree_path, args.seed, split=False)  # warm-up: caches, imports
            plains, splits = [], []
            for _ in range(args.repeats):
                plains.append(run_once(plugins, tree_path, args.seed, split=False))
                splits.append(run_once(plugins, tree_path, args.seed, split=True))
            report(tree_path.stem, plains, splits)
    except Exception as error:  # a benchmark reports; it says what broke and exits 1
        print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
        return 1
    print(f"\nload average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
