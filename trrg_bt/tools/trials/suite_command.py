"""`trrg-trials --all`: the suite's rows run over the same seeds, or its page made from the
runs saved by earlier ones (`--from-json`); the suite itself is in `suite`."""

from __future__ import annotations

import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from trrg_bt.errors import UsageError
from trrg_bt.runtime.runner import EXIT_FAULT, EXIT_SUCCESS
from trrg_bt.tools.cli import launch_options
from trrg_bt.tools.trials.batch import Engine, run_sweep
from trrg_bt.tools.trials.results import (
    TABLE_HEADER,
    TrialsInterrupted,
    TrialsReport,
    format_result,
    format_summary,
    judged_by,
)
from trrg_bt.tools.trials.suite import (
    Row,
    RowChoice,
    load_suite,
    rows_from_json,
    rows_to_json,
    run_suite,
    suite_markdown,
    suite_rows,
)


def suite_main(args, argv: Sequence[str] | None) -> int:
    """`trrg-trials --all`: every row of the suite over the same seeds, then the tables."""
    for flag, given, hint in (
        ("a tree file", args.tree, ""),
        ("--scene", args.scene, " (--scenes keeps the suite's rows on the scenes named)"),
        ("--scorer", args.scorer, ""),
        ("--sweep", args.sweep, ""),
        ("--record-failures", args.record_failures, ""),
    ):
        if given:
            raise UsageError(f"--all runs the suite's trees on their own scenes: drop {flag}{hint}")
    suite_path = Path(args.all)
    suite = load_suite(suite_path)
    markdown_path = Path(args.markdown) if args.markdown else None
    json_path = Path(args.json) if args.json else None
    for flag, path in (("--markdown", markdown_path), ("--json", json_path)):
        if path is not None and not path.parent.is_dir():
            raise UsageError(f"{flag}: directory '{path.parent}' does not exist")
    command = "trrg-trials " + shlex.join(list(argv) if argv is not None else sys.argv[1:])
    if args.from_json:
        for flag, given in (
            ("--tasks", args.tasks is not None),
            ("--scenes", args.scenes is not None),
            ("--closed-loop-only", args.closed_loop_only),
            ("--open-loop-only", args.open_loop_only),
        ):
            if given:
                raise UsageError(f"{flag} picks rows to run; --from-json runs nothing: drop it")
        return _tables_from_json(suite, args.from_json, markdown_path, command)
    tasks, scenes = (_names(given) for given in (args.tasks, args.scenes))
    choice = RowChoice(tasks, args.closed_loop_only, args.open_loop_only, scenes)
    choice.rows(suite)  # an unknown task or scene stops the command before anything runs
    args.tree = str(suite_path)  # a file that exists, replaced by each row's tree
    base = launch_options(args, args.first_seed)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    engine = Engine(args.engine, args.workers, isolate=True, address=args.address)

    def run_rows(options, rows: Sequence[Row]) -> list[TrialsReport]:
        first, scene = rows[0], f" on scene {rows[0].scene}" if rows[0].scene else ""
        also = [row.scorer for row in rows[1:]]
        judged = f", judged as {' and as '.join(r.task for r in rows)}" if also else ""
        print(f"\n## {first.task}: {first.tree}{scene}{judged}", flush=True)
        print(TABLE_HEADER, flush=True)
        (report,) = run_sweep(
            options,
            seeds,
            [{}],
            first.scorer,
            engine,
            None,
            None,
            lambda _report, trial: print(format_result(trial), flush=True),
            also_scorers=also,
        )
        reports = [judged_by(report, row.scorer or report.scorer) for row in rows]
        for row, row_report in zip(rows, reports, strict=True):
            if also:
                print(f"{row.task} (scorer {row_report.scorer}):")
            for line in format_summary(row_report.summary()):
                print(line)
        return reports

    print(
        f"trrg-trials --all {suite_path}: {len(suite.tasks)} tasks, seeds"
        f" {seeds[0]}..{seeds[-1]}, {engine.describe(len(seeds))}"
    )
    done: list[tuple[Row, TrialsReport]] = []
    interrupted = False
    try:
        for row_done in run_suite(suite, suite_path, base, run_rows, choice):
            done.append(row_done)
    except TrialsInterrupted:
        interrupted = True
        print(
            f"interrupted: {len(done)} of {len(suite_rows(suite))} rows done; the tables of those"
        )
    text = suite_markdown(
        suite, done, [command], seeds, hand_text(base, [report for _row, report in done])
    )
    _write_tables(text, markdown_path)
    if json_path is not None:
        json_path.write_text(json.dumps(rows_to_json(done, command), indent=2) + "\n")
        print(f"results written to {json_path}")
    sys.stdout.flush()
    broke = any(report.summary().errors for _row, report in done)
    return EXIT_FAULT if interrupted or broke else EXIT_SUCCESS


def hand_text(options, reports: Sequence[TrialsReport]) -> str:
    """Which simulated hand the runs were on, for the tables' header: from the builds the
    runs recorded (none on a backend with an exact hand), and the errors kept."""
    hand = _hand_of(reports)
    if options.hand_errors is not None and hand != "the nominal hand":
        hand += f", of its build errors only {', '.join(options.hand_errors) or 'none'}"
    return hand


def _write_tables(text: str, markdown_path: Path | None) -> None:
    if markdown_path is not None:
        markdown_path.write_text(text)
        print(f"\ntables written to {markdown_path}")
    else:
        print("\n" + text)


def _tables_from_json(suite, files: Sequence[str], markdown_path: Path | None, command: str) -> int:
    """`--all --from-json`: the tables of earlier runs, merged; nothing is run."""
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


def _names(given: str | None) -> tuple[str, ...] | None:
    """A comma-separated list's names (None if not given, or if it names none)."""
    names = () if given is None else tuple(filter(None, map(str.strip, given.split(","))))
    return names or None
