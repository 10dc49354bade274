"""Soak: one tree run back to back in one process, to find what a run leaves behind.

Each run goes through `trrg_bt.runtime.launch.launch` as `trrg-run` and `trrg-trials`
start one (a fresh backend, sensors and blackboard each time, the plugins loaded once),
seeds 0, 1, 2, ... The process's resident memory (VmRSS), open file descriptors and
threads (Python's and the OS's, which counts the simulator's and OpenCV's own) are read
after a garbage collection, RSS also once glibc's `malloc_trim` has handed back the free
heap pages it keeps (growth is judged by that one): before the first run, after it (when
the lazily imported simulator and perception have loaded: growth is measured from here)
and every `--every` runs, with the outcome counts at the end. Targets (issue 16): RSS
growth under 20 MB, no growth in descriptors or threads, no crash. It reports; it exits 0
whatever the figures (1 if a target is missed, with --strict).

    .venv/bin/python bench/soak.py                                  # both parts
    .venv/bin/python bench/soak.py --backend sim --runs 200         # card_pick on the simulator
    .venv/bin/python bench/soak.py --backend mock --runs 10000      # pen_rotate on the mock
    .venv/bin/python bench/soak.py --backend mock --minutes 20      # what fits in 20 minutes
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import datetime
import gc
import os
import platform
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).parents[1]
PARTS = {  # backend -> (tree, runs the issue asks for)
    "sim": (ROOT / "trees" / "card_pick.yaml", 200),
    "mock": (ROOT / "trees" / "pen_rotate.yaml", 10_000),
}
RSS_GROWTH_TARGET_MB = 20.0


@dataclass(frozen=True)
class Sample:
    runs: int
    wall_s: float
    rss_mb: float  # as the process found it, after a garbage collection
    trimmed_rss_mb: float | None  # after glibc's malloc_trim gave its free pages back
    fds: int
    python_threads: int
    os_threads: int

    @property
    def judged_rss_mb(self) -> float:
        return self.rss_mb if self.trimmed_rss_mb is None else self.trimmed_rss_mb

    def line(self) -> str:
        trimmed = "" if self.trimmed_rss_mb is None else f" (trimmed {self.trimmed_rss_mb:7.1f})"
        return (
            f"{self.runs:>7} runs {self.wall_s:>8.0f} s   RSS {self.rss_mb:7.1f} MB{trimmed}"
            f"   fds {self.fds:>3}   threads {self.python_threads} (OS {self.os_threads})"
        )


def _status_field(name: str) -> str:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(name + ":"):
            return line.split(":", 1)[1].strip()
    raise KeyError(name)


def _rss_mb() -> float:
    return int(_status_field("VmRSS").split()[0]) / 1024


def _trimmed_rss_mb() -> float | None:
    """RSS once glibc has returned its free heap pages (None: not glibc). Freed memory the
    allocator keeps for reuse is not a leak, and varies from sample to sample."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.malloc_trim(0)
    except (OSError, AttributeError):
        return None
    return _rss_mb()


def sample(runs: int, started_s: float) -> Sample:
    gc.collect()
    rss_mb = _rss_mb()
    return Sample(
        runs=runs,
        wall_s=time.perf_counter() - started_s,
        rss_mb=rss_mb,
        trimmed_rss_mb=_trimmed_rss_mb(),
        fds=len(os.listdir("/proc/self/fd")) - 1,  # less the listing's own descriptor
        python_threads=threading.active_count(),
        os_threads=int(_status_field("Threads")),
    )


def soak(backend: str, tree: Path, runs: int, minutes: float | None, every: int) -> bool:
    """Run `tree` on `backend` `runs` times (or for `minutes`); print the figures; True if
    the targets are met."""
    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.runtime.launch import LaunchOptions, launch

    started_s = time.perf_counter()
    deadline_s = None if minutes is None else started_s + minutes * 60
    plugins = load_plugins()
    shown = tree.relative_to(ROOT) if tree.is_relative_to(ROOT) else tree
    print(f"\n## {shown} on {backend}: up to {runs} runs", flush=True)
    if minutes is not None:
        print(f"   (no new run after {minutes:g} min)", flush=True)
    before = sample(0, started_s)
    print("before  " + before.line(), flush=True)
    outcomes: collections.Counter[str] = collections.Counter()
    warm = None
    done = 0
    run_wall_s = []
    for seed in range(runs):
        if deadline_s is not None and time.perf_counter() >= deadline_s:
            break
        run_started_s = time.perf_counter()
        try:
            result = launch(LaunchOptions(tree=tree, backend=backend, seed=seed), plugins=plugins)
            outcomes[result.outcome] += 1
        except Exception as error:  # a run that raises out of launch is a finding too
            outcomes[f"raised {type(error).__name__}"] += 1
        run_wall_s.append(time.perf_counter() - run_started_s)
        done += 1
        if done == 1:
            warm = sample(done, started_s)
            print("warm    " + warm.line(), flush=True)
        elif done % every == 0:
            print("        " + sample(done, started_s).line(), flush=True)
    end = sample(done, started_s)
    print("end     " + end.line(), flush=True)
    counts = ", ".join(f"{name} {count}" for name, count in sorted(outcomes.items()))
    print(f"outcomes: {counts}")
    if run_wall_s:
        ordered = sorted(run_wall_s)
        print(
            f"wall time per run: median {ordered[len(ordered) // 2]:.2f} s,"
            f" first {run_wall_s[0]:.2f} s, max {ordered[-1]:.2f} s"
        )
    if warm is None:
        print("no run finished: nothing to compare")
        return False
    growth_mb = end.judged_rss_mb - warm.judged_rss_mb
    raw_growth_mb = end.rss_mb - warm.rss_mb
    fd_growth = end.fds - warm.fds
    thread_growth = (end.python_threads - warm.python_threads, end.os_threads - warm.os_threads)
    ok = growth_mb < RSS_GROWTH_TARGET_MB and fd_growth <= 0 and max(thread_growth) <= 0
    print(
        f"growth after the first run, over {done - 1} runs: RSS {growth_mb:+.1f} MB"
        + ("" if end.trimmed_rss_mb is None else f" trimmed ({raw_growth_mb:+.1f} untrimmed)")
        + f" (target < {RSS_GROWTH_TARGET_MB:g}), fds {fd_growth:+d}, threads"
        f" {thread_growth[0]:+d} (OS {thread_growth[1]:+d}) (targets 0): "
        + ("PASS" if ok else "FAIL")
    )
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=sorted(PARTS), help="one part only (default both)")
    parser.add_argument("--tree", type=Path, help="tree file (default: the part's)")
    parser.add_argument("--runs", type=int, help="runs (default: 200 on sim, 10000 on mock)")
    parser.add_argument("--minutes", type=float, help="start no run after this many minutes")
    parser.add_argument(
        "--every", type=int, default=0, help="sample every N runs (default runs/10)"
    )
    parser.add_argument("--strict", action="store_true", help="exit 1 if a target is missed")
    args = parser.parse_args(argv)
    parts = [args.backend] if args.backend else ["sim", "mock"]
    load = os.getloadavg()
    print(
        f"soak, {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC;"
        f" {platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()},"
        f" load average {load[0]:.1f}"
    )
    ok = True
    for backend in parts:
        tree, default_runs = PARTS[backend]
        tree = (args.tree or tree).resolve()
        runs = args.runs or default_runs
        every = args.every or max(1, runs // 10)
        ok = soak(backend, tree, runs, args.minutes, every) and ok
    print(f"\nload average at the end {os.getloadavg()[0]:.1f}")
    return 1 if args.strict and not ok else 0


if __name__ == "__main__":
    sys.exit(main())
