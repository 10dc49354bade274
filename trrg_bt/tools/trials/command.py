"""trrg-trials: the command line of trials and sweeps."""

from __future__ import annotations

import itertools
import json
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from trrg_bt.errors import UsageError, brief
from trrg_bt.runtime.runner import EXIT_FAULT, EXIT_SUCCESS
from trrg_bt.tools.cli import (
    _guarded,
    _Parser,
    _seed,
    add_launch_flags,
    launch_options,
    parse_set,
    whole_number,
)
from trrg_bt.tools.trials.batch import ENGINES, Engine, run_sweep
from trrg_bt.tools.trials.results import (
    TABLE_HEADER,
    TrialResult,
    TrialsInterrupted,
    TrialsReport,
    format_result,
    format_summary,
)
from trrg_bt.tools.trials.runs import DEFAULT_TIMEOUT_S
from trrg_bt.tools.trials.suite import SUITE_FILE, made_here

MAX_SETTINGS = 1000  # a grid larger than this is a typo, not a plan


def _count(what: str) -> Callable[[str], int]:
    return whole_number(1, f"expected 1 or more {what}, got {{value}}")


def split_values(text: str) -> list[str]:
    """`v1,v2,...` split at the commas outside brackets and quotes (`[0, 1],[2, 3]` is two)."""
    values, current, depth, quote = [], [], 0, ""
    for char in text:
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append("".join(current))
            current = []
            continue
        current.append(char)
    values.append("".join(current))
    return values


def sweep_grid(items: Sequence[str]) -> list[dict[str, Any]]:
    """Every combination of `key=v1,v2,...` items, the first key varying slowest."""
    axes: list[list[dict[str, Any]]] = []
    keys: set[str] = set()
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or not text.strip():
            raise UsageError(f"--sweep expects key=v1,v2,..., got {brief(item)}")
        if key in keys:
            raise UsageError(f"--sweep names '{key}' twice: give all its values in one")
        keys.add(key)
        axes.append([parse_set([f"{key}={value}"]) for value in split_values(text)])
    grid = [dict(kv for part in combo for kv in part.items()) for combo in itertools.product(*axes)]
    if len(grid) > MAX_SETTINGS:
        raise UsageError(f"--sweep makes {len(grid):,} settings, more than {MAX_SETTINGS:,}")
    return grid


def setting_text(sets: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in sets.items()) or "(the tree's own)"


def ranked(reports: list[TrialsReport]) -> list[TrialsReport]:
    """Best first: higher success rate, then shorter median time to success."""

    def key(report: TrialsReport):
        summary = report.summary()
        median = summary.time_to_success_median_s
        return (-summary.rate, median if median is not None else float("inf"))

    return sorted(reports, key=key)


def sweep_table(reports: list[TrialsReport]) -> list[str]:
    lines = [f"{'successes':>10} {'rate':>5} {'95% Wilson':>12} {'median s':>9}  setting"]
    for report in ranked(reports):
        s = report.summary()
        low, high = s.interval_95
        median = "-" if s.time_to_success_median_s is None else f"{s.time_to_success_median_s:.2f}"
        lines.append(
            f"{s.successes:>5}/{s.trials:<4} {s.rate:>5.0%} {f'{low:.0%}-{high:.0%}':>12}"
            f" {median:>9}  {setting_text(report.sets)}"
        )
    return lines


class Progress:
    """A progress bar (rate, elapsed, ETA) on stderr when it is a terminal; silent else."""

    def __init__(self, total: int):
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", file=sys.stderr, dynamic_ncols=True)

    def print(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def advance(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@_guarded
def trials_main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(
        prog="trrg-trials",
        description="Run a tree over N randomised seeds and score each run from the"
        " simulator's ground truth: success rate (95% Wilson interval) and time to success.",
    )
    add_launch_flags(parser, timeout_s=DEFAULT_TIMEOUT_S, tree_optional=True)
    parser.add_argument(
        "--seeds", type=_count("seeds"), metavar="N", help="number of seeds to run (required)"
    )
    parser.add_argument(
        "--first-seed", type=_seed, default=0, metavar="S", help="seeds S..S+N-1 (default 0)"
    )
    parser.add_argument(
        "--workers",
        type=_count("workers"),
        default=1,
        metavar="K",
        help="local engine: runs in parallel, one process each (default 1)",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="local",
        help="local: worker processes here (default); ray: one Ray task per run",
    )
    parser.add_argument(
        "--address", metavar="ADDR", help="--engine ray: the cluster (default: start Ray here)"
    )
    parser.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="run every seed under each value of a blackboard key (repeatable: a grid)",
    )
    parser.add_argument(
        "--record-failures",
        metavar="DIR",
        help="record every run; keep the rerun recordings of the failed ones in DIR",
    )
    parser.add_argument("--scorer", help="scorer to judge runs with (default: the tree's 'scorer')")
    parser.add_argument("--json", metavar="FILE", help="write every run's result as JSON")
    parser.add_argument(
        "--all",
        nargs="?",
        const=str(SUITE_FILE),
        metavar="SUITE",
        help="instead of one tree, every task of the suite file (default docs/results.yaml):"
        " closed-loop trees and open-loop twins on the same seeds, and the paper's claims",
    )
    parser.add_argument(
        "--markdown", metavar="FILE", help="--all: write the tables as Markdown (docs/results.md)"
    )
    parser.add_argument(
        "--tasks",
        metavar="NAME,...",
        help="--all: run only these tasks of the suite (their runs merge with the rest's by"
        " --from-json)",
    )
    parser.add_argument(
        "--scenes",
        metavar="NAME,...",
        help="--all: run only the rows on these of the tasks' listed scenes (a long task in"
        " parts; their runs merge with the rest's by --from-json)",
    )
    parser.add_argument(
        "--closed-loop-only",
        action="store_true",
        help="--all: run only each task's closed-loop tree, not its open-loop twins",
    )
    parser.add_argument(
        "--open-loop-only",
        action="store_true",
        help="--all: run only each task's open-loop twins, not its closed-loop tree",
    )
    parser.add_argument(
        "--from-json",
        nargs="+",
        metavar="FILE",
        help="--all: make the tables from the --json files of earlier --all runs (their runs"
        " merged by seed) instead of running",
    )
    args = parser.parse_args(argv)
    if args.seeds is None and not (args.all is not None and args.from_json):
        raise UsageError("--seeds N is required: the number of seeds to run")
    if args.all is not None:
        from trrg_bt.tools.trials.suite_command import suite_main

        return suite_main(args, argv)
    if args.tree is None:
        raise UsageError("give a tree file, or --all for the suite's trees")
    for flag, given in (
        ("--markdown", args.markdown),
        ("--from-json", args.from_json),
        ("--tasks", args.tasks),
        ("--scenes", args.scenes),
        ("--closed-loop-only", args.closed_loop_only),
        ("--open-loop-only", args.open_loop_only),
    ):
        if given:
            raise UsageError(f"{flag} is for the suite of --all: give --all too")
    if args.address and args.engine != "ray":
        raise UsageError("--address names a Ray cluster: give --engine ray too")
    options = launch_options(args, args.first_seed)
    json_path = Path(args.json) if args.json else None
    if json_path is not None and not json_path.parent.is_dir():
        raise UsageError(f"--json: directory '{json_path.parent}' does not exist")
    record_dir = _recordings_folder(args.record_failures) if args.record_failures else None
    grid = sweep_grid(args.sweep) if args.sweep else [{}]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    engine = Engine(args.engine, args.workers, isolate=True, address=args.address)
    sweeping = bool(args.sweep)
    progress: Progress | None = None

    def start(reports: list[TrialsReport]) -> None:
        nonlocal progress
        settings = f", {len(grid)} settings" if sweeping else ""
        print(
            f"trrg-trials {args.tree}: seeds {seeds[0]}..{seeds[-1]}{settings} on backend"
            f" '{reports[0].backend}', scorer '{reports[0].scorer}',"
            f" {engine.describe(len(seeds) * len(grid))}"
        )
        print(TABLE_HEADER if not sweeping else "", flush=True, end="\n" if not sweeping else "")
        progress = Progress(len(seeds) * len(grid))

    def result(report: TrialsReport, trial: TrialResult) -> None:
        assert progress is not None
        if not sweeping:
            progress.print(format_result(trial))
        progress.advance()

    try:
        reports = run_sweep(
            options, seeds, grid, args.scorer, engine, None, start, result, record_dir
        )
    except TrialsInterrupted as interrupted:
        if progress is not None:
            progress.close()
        print(
            f"interrupted: {interrupted.done} of {interrupted.planned}"
            f" {'runs' if sweeping else 'seeds'} done,"
            f" {interrupted.stopped} run{'s' if interrupted.stopped != 1 else ''} in progress"
            " stopped in the safe stop"
        )
        _summaries(interrupted.reports, sweeping, seeds, partial=True)
        sys.stdout.flush()
        return EXIT_FAULT
    if progress is not None:
        progress.close()
    _summaries(reports, sweeping, seeds)
    if record_dir is not None:
        failed = sum(not t.success for r in reports for t in r.results)
        print(f"recordings of the {failed} failed run(s) in {record_dir}")
    if json_path is not None:
        data = (
            reports[0].to_json() if not sweeping else {"settings": [r.to_json() for r in reports]}
        )
        # what makes the runs again: the command (its --set values, the hand's options)
        data["command"] = "trrg-trials " + shlex.join(
            list(argv) if argv is not None else sys.argv[1:]
        )
        data["made"] = made_here()
        json_path.write_text(json.dumps(data, indent=2) + "\n")
        print(f"results written to {json_path}")
    sys.stdout.flush()
    return EXIT_FAULT if any(r.summary().errors for r in reports) else EXIT_SUCCESS


def _recordings_folder(text: str) -> Path:
    folder = Path(text)
    if not folder.parent.is_dir():
        raise UsageError(f"--record-failures: directory '{folder.parent}' does not exist")
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--record-failures: '{folder}' is not a directory")
    folder.mkdir(exist_ok=True)
    return folder


def _summaries(reports: list[TrialsReport], sweeping: bool, seeds: range, partial=False) -> None:
    done = [r for r in reports if r.results]
    if not done:
        return
    if not sweeping:
        for line in format_summary(done[0].summary()):
            print(line)
        return
    for line in sweep_table(done):
        print(line)
    best = ranked(done)[0]
    if not partial:
        print(
            f"best: {setting_text(best.sets)}, chosen on seeds {seeds[0]}..{seeds[-1]}: check it"
            f" on others (--first-seed {seeds[-1] + 1})"
        )
    errors = sum(r.summary().errors for r in done)
    if errors:
        print(f"{errors} trial(s) broke: see --json for their detail")
