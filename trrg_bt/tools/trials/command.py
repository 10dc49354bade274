"""trrg-trials: the command line of trials and sweeps."""

from __future__ import annotations

import itertools
import json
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
from trrg_bt.tools.trials.suite import SUITE_FILE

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
        return suite_main(args, argv)
    if args.tree is None:
        raise UsageError("give a tree file, or --all for the suite's trees")
    if args.markdown or args.from_json:
        flag = "--markdown" if args.markdown else "--from-json"
        raise UsageError(f"{flag} is for the tables of --all: give --all too")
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


def suite_main(args, argv: Sequence[str] | None) -> int:
    """`trrg-trials --all`: every row of the suite over the same seeds, then the tables."""
    import shlex

    from trrg_bt.tools.trials.suite import (
        Row,
        load_suite,
        rows_to_json,
        run_suite,
        suite_markdown,
        suite_rows,
    )

    for flag, given in (
        ("a tree file", args.tree),
        ("--scene", args.scene),
        ("--scorer", args.scorer),
        ("--sweep", args.sweep),
        ("--record-failures", args.record_failures),
    ):
        if given:
            raise UsageError(f"--all runs the suite's trees on their own scenes: drop {flag}")
    suite_path = Path(args.all)
    suite = load_suite(suite_path)
    markdown_path = Path(args.markdown) if args.markdown else None
    json_path = Path(args.json) if args.json else None
    for flag, path in (("--markdown", markdown_path), ("--json", json_path)):
        if path is not None and not path.parent.is_dir():
            raise UsageError(f"{flag}: directory '{path.parent}' does not exist")
    command = "trrg-trials " + shlex.join(list(argv) if argv is not None else sys.argv[1:])
    if args.from_json:
        return _tables_from_json(suite, args.from_json, markdown_path, command)
    args.tree = str(suite_path)  # a file that exists, replaced by each row's tree
    base = launch_options(args, args.first_seed)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    engine = Engine(args.engine, args.workers, isolate=True, address=args.address)

    def run_row(options, row) -> TrialsReport:
        scene = f" on scene {row.scene}" if row.scene else ""
        print(f"\n## {row.task}: {row.tree}{scene}", flush=True)
        print(TABLE_HEADER, flush=True)
        (report,) = run_sweep(
            options,
            seeds,
            [{}],
            row.scorer,
            engine,
            None,
            None,
            lambda _report, trial: print(format_result(trial), flush=True),
        )
        for line in format_summary(report.summary()):
            print(line)
        return report

    print(
        f"trrg-trials --all {suite_path}: {len(suite.tasks)} tasks, seeds"
        f" {seeds[0]}..{seeds[-1]}, {engine.describe(len(seeds))}"
    )
    done: list[tuple[Row, TrialsReport]] = []
    interrupted = False
    try:
        for row_done in run_suite(suite, suite_path, base, run_row):
            done.append(row_done)
    except TrialsInterrupted:
        interrupted = True
        print(
            f"interrupted: {len(done)} of {len(suite_rows(suite))} rows done; the tables of those"
        )
    text = suite_markdown(suite, done, [command], seeds, hand_text(base))
    _write_tables(text, markdown_path)
    if json_path is not None:
        json_path.write_text(json.dumps(rows_to_json(done, command), indent=2) + "\n")
        print(f"results written to {json_path}")
    sys.stdout.flush()
    broke = any(report.summary().errors for _row, report in done)
    return EXIT_FAULT if interrupted or broke else EXIT_SUCCESS


def hand_text(options) -> str:
    """Which simulated hand the runs were on, for the tables' header."""
    if options.ideal_hand:
        return "the nominal hand"
    return "the imperfect hand" + (" without pokes" if options.undisturbed else " with its pokes")


def _write_tables(text: str, markdown_path: Path | None) -> None:
    if markdown_path is not None:
        markdown_path.write_text(text)
        print(f"\ntables written to {markdown_path}")
    else:
        print("\n" + text)


def _tables_from_json(suite, files: Sequence[str], markdown_path: Path | None, command: str) -> int:
    """`--all --from-json`: the tables of earlier runs, merged; nothing is run."""
    from trrg_bt.tools.trials.suite import rows_from_json, suite_markdown

    loaded = []
    for name in files:
        try:
            loaded.append(json.loads(Path(name).read_text()))
        except (OSError, ValueError) as error:
            raise UsageError(f"--from-json: cannot read '{name}': {error}") from None
    try:
        done, commands, made = rows_from_json(suite, loaded)
    except (KeyError, TypeError) as error:
        raise UsageError(f"--from-json: not the --json of trrg-trials --all ({error})") from None
    if not done:
        raise UsageError("--from-json: the files hold no row of this suite")
    seeds = sorted({r.seed for _row, report in done for r in report.results})
    hand = _hand_of([report for _row, report in done])
    text = suite_markdown(suite, done, [*commands, command], seeds, hand, made)
    _write_tables(text, markdown_path)
    return EXIT_SUCCESS


def _hand_of(reports: Sequence[TrialsReport]) -> str:
    """Which simulated hand the runs saved were on, from the builds they record."""
    builds = [r.hand for report in reports for r in report.results if r.hand]
    if not any(any(build.get("pivot_zero_error_deg", ())) for build in builds):
        return "the nominal hand"
    pokes = any(build.get("pokes") for build in builds)
    return "the imperfect hand" + (" with its pokes" if pokes else " without pokes")
