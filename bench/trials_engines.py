"""Trials engines: the same seeds of one tree on the local pool and on a local Ray instance,
seeds per minute side by side.

Each engine runs `--seeds` seeds (from `--first-seed`) of the tree through
`trrg_bt.tools.trials.run_trials_of`, as `trrg-trials` does: the local pool with `--workers`
processes, then Ray started on this machine (one CPU per task, as many tasks at a time as
the machine has CPUs). Wall time covers the whole batch, start-up included (the worker
processes, Ray's own processes), after one calibration made beforehand. The per-seed
results must be the same on both; the script says so if not. Reports; exits 0 whatever the
numbers (1 on an error).

    .venv/bin/python bench/trials_engines.py [--tree TREE] [--seeds 12] [--workers 2]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from importlib.metadata import version
from pathlib import Path

from trrg_bt.runtime.launch import LaunchOptions
from trrg_bt.tools.trials import run_trials_of

ROOT = Path(__file__).resolve().parent.parent


def timed(options: LaunchOptions, seeds: range, engine: str, workers: int):
    started = time.perf_counter()
    report = run_trials_of(options, seeds, workers=workers, isolate=True, engine=engine)
    return report, time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tree", default=str(ROOT / "trees/card_pick.yaml"))
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    options = LaunchOptions(tree=Path(args.tree), timeout_s=120.0)
    print("# Trials engines")
    print(
        f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; {platform.machine()},"
        f" {os.cpu_count()} cores, Python {platform.python_version()}, ray {version('ray')};"
        f" {args.tree}, seeds {seeds[0]}..{seeds[-1]}; load average {os.getloadavg()[0]:.1f}"
    )
    try:
        run_trials_of(options, seeds[:1], workers=1)  # calibrate once, outside the timing
        pool, pool_s = timed(options, seeds, "local", args.workers)
        ray, ray_s = timed(options, seeds, "ray", args.workers)
    except Exception as error:  # a benchmark reports; it says what broke and exits 1
        print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
        return 1
    print("\n| engine | seeds | wall s | seeds/min | successes |")
    print("|---|---:|---:|---:|---:|")
    for name, report, seconds in (
        (f"local pool, {args.workers} workers", pool, pool_s),
        ("local Ray", ray, ray_s),
    ):
        summary = report.summary()
        print(
            f"| {name} | {summary.trials} | {seconds:.1f} | {60 * summary.trials / seconds:.1f} |"
            f" {summary.successes}/{summary.trials} |"
        )
    print(f"\nRay / local pool, seeds per minute: {pool_s / ray_s:.2f}")
    same = [(r.seed, r.outcome, r.success, r.time_to_success_s) for r in pool.results] == [
        (r.seed, r.outcome, r.success, r.time_to_success_s) for r in ray.results
    ]
    print("per-seed results: " + ("the same on both engines" if same else "DIFFERENT"))
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
