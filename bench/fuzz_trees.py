"""Long fuzz of trrg-validate: the generators of tests/test_fuzz_trees.py, for many cases.

Half the cases are random trees built from the node catalogue and then mutated, half are
byte-level mutations of the shipped trees (tests/tree_fuzzing.py says what each does).
Each is validated in-process by `trrg_bt.tools.cli.validate_main` with the plugins loaded
once, and its exit code and CPU time are counted. A crash is an exit other than 0, 1 or
2, an exception out of validate_main, or a traceback printed; a slow case is one over 1 s
of CPU. Target (issue 16): 0 crashes and 0 slow cases. Cases are drawn from `--seed`, so a
run can be repeated; the first few crashes are written to `--keep` with what they printed.
Stopped early (Ctrl-C, SIGTERM), it reports the cases done. It reports; it exits 0
whatever the numbers (1 on an error).

    .venv/bin/python bench/fuzz_trees.py --cases 100000 [--seed 0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import collections
import datetime
import os
import platform
import resource
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the generators live beside the test that runs them

import tree_fuzzing  # noqa: E402
from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

from trrg_bt.hooks.manager import load_plugins  # noqa: E402
from trrg_bt.runtime.launch import catalogue  # noqa: E402

SLOW_CPU_S = 1.0
CHUNK = 1_000
KEEP_AT_MOST = 20


class Tally:
    """Outcome counts of one generator's cases."""

    def __init__(self, name: str, keep: Path | None):
        self.name = name
        self.keep = keep
        self.codes: collections.Counter[str] = collections.Counter()
        self.cases = 0
        self.slow = 0
        self.crashes = 0
        self.cpu_s = 0.0
        self.slowest_s = 0.0

    def add(self, data: bytes, where: Path, trees_copy: Path) -> None:
        try:
            outcome = tree_fuzzing.validate_case(data, where, trees_copy)
        except KeyboardInterrupt:
            raise  # the run is being stopped, not the case failing
        except BaseException as error:  # noqa: BLE001 - what the fuzz is looking for
            outcome = tree_fuzzing.Outcome(-1, 0.0, f"{type(error).__name__}: {error}")
        self.cases += 1
        self.cpu_s += outcome.cpu_s
        self.slowest_s = max(self.slowest_s, outcome.cpu_s)
        self.codes["exception" if outcome.code == -1 else f"exit {outcome.code}"] += 1
        crashed = outcome.code not in (0, 1, 2) or "Traceback" in outcome.output
        self.slow += outcome.cpu_s >= SLOW_CPU_S
        self.crashes += crashed
        if (crashed or outcome.cpu_s >= SLOW_CPU_S) and self.keep is not None:
            self._keep(data, outcome)

    def _keep(self, data: bytes, outcome: tree_fuzzing.Outcome) -> None:
        kept = len(list(self.keep.glob(f"{self.name}_*.yaml")))
        if kept < KEEP_AT_MOST:
            self.keep.mkdir(parents=True, exist_ok=True)
            (self.keep / f"{self.name}_{kept}.yaml").write_bytes(data)
            (self.keep / f"{self.name}_{kept}.txt").write_text(tree_fuzzing.describe(data, outcome))


def run(strategies, tallies: list[Tally], cases: int, chosen_seed: int, trees_copy: Path):
    """`cases` of each strategy, in rounds of CHUNK that take turns, each round from its own
    seed: one long hypothesis run keeps a record of every choice it made, and slows as it
    grows; and a run stopped early has counts of both generators."""
    for first in range(0, cases, CHUNK):
        for strategy, tally in zip(strategies, tallies, strict=True):
            round_seed = chosen_seed * 1_000_003 + first
            run_round(strategy, min(CHUNK, cases - first), round_seed, tally, trees_copy)
        done = ", ".join(f"{t.name} {t.cases:,} ({t.crashes} crashes)" for t in tallies)
        print(f"  {done}", file=sys.stderr, flush=True)  # how far a long run has got


def run_round(strategy, cases: int, chosen_seed: int, tally: Tally, trees_copy: Path) -> None:
    @seed(chosen_seed)
    @settings(
        max_examples=cases,
        database=None,
        deadline=None,
        phases=("generate",),  # count cases; shrinking a failure is the test's job
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def case(drawn):
        tally.add(drawn[0], drawn[1], trees_copy)

    case()


def report(tallies: list[Tally], args, wall_s: float) -> None:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    total = sum(t.cases for t in tallies)
    print("Fuzzed trrg-validate: outcome counts")
    print(
        f"  {datetime.date.today()}, Python {platform.python_version()}, {platform.machine()},"
        f" {os.cpu_count()} CPUs, load average {load:.2f}; seed {args.seed}\n"
        f"  {total:,} cases in {wall_s:.0f} s ({total / wall_s:.0f} cases/s), peak memory"
        f" {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB\n"
    )
    print(
        f"  {'generator':<10} {'cases':>8} {'exit 0':>8} {'exit 1':>7} {'exit 2':>8}"
        f" {'crashes':>8} {'slow':>5} {'mean ms':>8} {'max ms':>7}"
    )
    for t in tallies:
        mean_ms = 1000 * t.cpu_s / max(t.cases, 1)
        print(
            f"  {t.name:<10} {t.cases:>8,} {t.codes['exit 0']:>8,} {t.codes['exit 1']:>7,}"
            f" {t.codes['exit 2']:>8,} {t.crashes:>8,} {t.slow:>5,} {mean_ms:>8.1f}"
            f" {1000 * t.slowest_s:>7.0f}"
        )
    others = sum((t.codes for t in tallies), collections.Counter())
    others = {k: v for k, v in others.items() if k not in ("exit 0", "exit 1", "exit 2")}
    if others:
        print(f"\n  other outcomes: {dict(others)}")
    crashes = sum(t.crashes for t in tallies)
    slow = sum(t.slow for t in tallies)
    verdict = "PASS" if crashes == 0 and slow == 0 else "FAIL"
    print(f"\n  target: 0 crashes, 0 cases over {SLOW_CPU_S:g} s CPU: {verdict}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000, help="cases in all (half each)")
    parser.add_argument("--seed", type=int, default=0, help="where the cases are drawn from")
    parser.add_argument("--keep", type=Path, help="write crashing and slow cases here")
    args = parser.parse_args(argv)
    if args.cases < 2:
        parser.error("--cases must be at least 2")
    tallies = [Tally("grammar", args.keep), Tally("bytes", args.keep)]
    strategies = [tree_fuzzing.grammar_cases(catalogue(load_plugins())), tree_fuzzing.byte_cases()]
    started = time.perf_counter()
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # `kill`: report, as Ctrl-C does
    with tempfile.TemporaryDirectory() as directory, tree_fuzzing.plugins_loaded_once():
        trees_copy = tree_fuzzing.copy_of_trees(Path(directory))
        try:
            run(strategies, tallies, args.cases // 2, args.seed, trees_copy)
        except KeyboardInterrupt:
            print("  stopped early: the counts so far", file=sys.stderr)
    report(tallies, args, time.perf_counter() - started)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
