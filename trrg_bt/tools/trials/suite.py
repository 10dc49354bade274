"""The suite: every task's closed-loop tree and its open-loop twins over the same seeds,
with the paper's claims judged from the figures (`trrg-trials --all`; docs/results.md is
its Markdown).

The suite file (`docs/results.yaml`) is a settings file: read with a tree's positions and
checks, so a typo in it is reported at `file:line:col` with its dotted path. Each task
runs its closed-loop tree and then each open-loop twin on each of its scenes; a claim
names a task (and a tree of it, by default the closed-loop one) and the figures that
reproduce it: a success rate at least or at most some share, and optionally what the
failures' details say (a dropped object, not merely a failed one).
"""

from __future__ import annotations

import collections
import dataclasses
import datetime
import platform
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trrg_bt.errors import UsageError, did_you_mean
from trrg_bt.runtime.launch import LaunchOptions
from trrg_bt.tools.trials.results import TrialsReport, TrialsSummary, report_from_json
from trrg_bt.tree.params import param
from trrg_bt.tree.settings_file import load_settings

SUITE_FILE = Path("docs") / "results.yaml"
RUNNER_FAILURE = "the trial broke"  # what a failure without a scorer's detail is counted as


@dataclass(frozen=True)
class SuiteTask:
    """One task: its closed-loop tree, its open-loop twins and the scenes they run on."""

    task: str = param("the task's name in the tables")
    closed_loop: str = param("the closed-loop tree file, in the suite's trees_folder")
    open_loop: tuple[str, ...] = param(
        "its open-loop twins (tree files), run on the same scenes and seeds", ()
    )
    scenes: tuple[str, ...] = param("scenes to run on (default: the closed-loop tree's own)", ())
    scorer: str | None = param("the scorer judging its runs (default: each tree's own)", None)

    def trees(self) -> tuple[str, ...]:
        return (self.closed_loop, *self.open_loop)


@dataclass(frozen=True)
class SuiteClaim:
    """A claim of the paper and the figures of one of the suite's trees that reproduce it."""

    claim: str = param("what the paper claims, in a few words")
    task: str = param("the task whose runs judge it")
    source: str = param("where the paper says it (section or figure) and in which words", "")
    tree: str | None = param(
        "the tree (a file of the task) whose runs judge it; default the closed-loop one", None
    )
    rate_at_least: float | None = param(
        "reproduced only if that tree succeeds at least this often, over all its scenes",
        None,
        range=(0.0, 1.0),
    )
    rate_at_most: float | None = param(
        "reproduced only if that tree succeeds at most this often", None, range=(0.0, 1.0)
    )
    failures_say: str | None = param(
        "reproduced only if at least `failures_share` of its failures' details contain this"
        " (case ignored)",
        None,
    )
    failures_share: float = param("see failures_say", 0.5, range=(0.0, 1.0))
    note: str = param("what is known of why it is or is not reproduced", "")


@dataclass(frozen=True)
class Suite:
    """What `trrg-trials --all` runs and how its Markdown lays it out."""

    tasks: tuple[SuiteTask, ...] = param("the tasks, in the table's order")
    trees_folder: str = param("where the tree files are, relative to the suite file", ".")
    preface: str = param("a paragraph under the page's title (what else to read)", "")
    claims: tuple[SuiteClaim, ...] = param("the paper's claims, judged from the figures", ())
    tuned_on_seeds: tuple[int, ...] = param(
        "[first, last]: the seeds the trees were tuned on; the table gives the other seeds'"
        " figure apart",
        (),
    )
    version: int = param("the suite file's format", 1, choices=(1,))

    def __post_init__(self) -> None:
        if self.tuned_on_seeds and len(self.tuned_on_seeds) != 2:
            raise ValueError("tuned_on_seeds is [first, last], two seeds")
        names = [t.task for t in self.tasks]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise ValueError(f"task {twice[0]!r} is named twice: a claim could not tell which")
        for claim in self.claims:
            if claim.task not in names:
                raise ValueError(f"claim {claim.claim!r} names task {claim.task!r}, not in tasks")
            task = self.tasks[names.index(claim.task)]
            if claim.tree is not None and claim.tree not in task.trees():
                raise ValueError(
                    f"claim {claim.claim!r} names tree {claim.tree!r}, not one of task"
                    f" {claim.task!r}'s: {', '.join(task.trees())}"
                )


def load_suite(path: Path) -> Suite:
    """The suite in `path`.

    Raises:
        UsageError: the file is missing; TreeErrors: what is wrong in it, with positions.
    """
    if not path.is_file():
        raise UsageError(f"--all: suite file '{path}' not found")
    return load_settings(path, Suite)


@dataclass(frozen=True)
class Row:
    """One tree of a task on one scene (None: the tree's own)."""

    task: str
    tree: str  # as the suite file writes it
    scene: str | None
    closed_loop: bool
    scorer: str | None = None  # None: the tree's own


def suite_rows(suite: Suite) -> list[Row]:
    """Every (task, scene, tree) the suite runs, closed loop first on each scene."""
    rows = []
    for task in suite.tasks:
        for scene in task.scenes or (None,):
            for tree in task.trees():
                rows.append(Row(task.task, tree, scene, tree == task.closed_loop, task.scorer))
    return rows


@dataclass(frozen=True)
class RowChoice:
    """Which of a suite's rows to run: part of it, on its own seeds, to be merged with the
    rest by `--from-json` (`--tasks`, `--scenes`, `--closed-loop-only`, `--open-loop-only`)."""

    tasks: tuple[str, ...] | None = None  # None: every task
    closed_loop_only: bool = False
    open_loop_only: bool = False
    scenes: tuple[str, ...] | None = None  # None: every row; else the rows of tasks' `scenes`

    def rows(self, suite: Suite) -> list[Row]:
        """The suite's rows this choice keeps.

        Raises:
            UsageError: a task or scene named is not in the suite, or both loops are left
                out.
        """
        if self.closed_loop_only and self.open_loop_only:
            raise UsageError("--closed-loop-only and --open-loop-only leave nothing to run")
        names = [task.task for task in suite.tasks]
        for name in self.tasks or ():
            if name not in names:
                raise UsageError(
                    f"--tasks: no task '{name}' in the suite{did_you_mean(name, names)};"
                    f" its tasks are {', '.join(names)}"
                )
        listed = sorted({row.scene for row in suite_rows(suite) if row.scene is not None})
        for name in self.scenes or ():
            if name not in listed:
                raise UsageError(
                    f"--scenes: no task of the suite lists scene '{name}'"
                    f"{did_you_mean(name, listed)}; the scenes its tasks list are"
                    f" {', '.join(listed) or 'none'}"
                )
        return [
            row
            for row in suite_rows(suite)
            if (self.tasks is None or row.task in self.tasks)
            and (self.scenes is None or row.scene in self.scenes)
            and not (self.closed_loop_only and not row.closed_loop)
            and not (self.open_loop_only and row.closed_loop)
        ]


def shared_runs(rows: Sequence[Row]) -> list[list[Row]]:
    """The rows grouped by the runs they judge (one tree on one scene), in the order each
    first comes; in a group the rows judged by the tree's own scorer come first."""
    groups: dict[tuple[str, str | None], list[Row]] = {}
    for row in rows:
        groups.setdefault((row.tree, row.scene), []).append(row)
    return [sorted(group, key=lambda row: row.scorer is not None) for group in groups.values()]


def run_suite(
    suite: Suite,
    suite_path: Path,
    base: LaunchOptions,
    run_rows: Callable[[LaunchOptions, Sequence[Row]], Sequence[TrialsReport]],
    choice: RowChoice = RowChoice(),
) -> Iterator[tuple[Row, TrialsReport]]:
    """Each row `choice` keeps and its report, group by group (`shared_runs`): `run_rows`
    is given the options of `base` with the group's tree and scene and runs them once,
    judged by each row's scorer, a report per row. Every tree file is checked to exist
    before the first run."""
    folder = suite_path.parent / suite.trees_folder
    rows = choice.rows(suite)
    for row in rows:
        if not (folder / row.tree).is_file():
            raise UsageError(f"{suite_path}: task '{row.task}' names tree '{row.tree}': not found")
    for group in shared_runs(rows):
        first = group[0]
        options = dataclasses.replace(base, tree=folder / first.tree, scene=first.scene)
        yield from zip(group, run_rows(options, group), strict=True)


# --- the Markdown ------------------------------------------------------------------------
def failure_kinds(report: TrialsReport) -> str:
    """The failures counted by kind: a scorer's detail up to its first colon or comma,
    numbers left out ('dropped (3), 2 cards off the deck (1)'), most common first."""
    kinds: collections.Counter[str] = collections.Counter()
    for result in report.results:
        if result.success:
            continue
        text = result.error or result.detail or RUNNER_FAILURE
        kind = re.split(r"[:;,(]", text, maxsplit=1)[0]
        kind = re.sub(r"[-+]?\d[\d.]*", "N", kind).strip() or RUNNER_FAILURE
        kinds[kind] += 1
    return ", ".join(f"{kind} ({count})" for kind, count in kinds.most_common()) or "none"


def rate_text(summary: TrialsSummary) -> str:
    low, high = summary.interval_95
    return (
        f"{summary.successes}/{summary.trials} = {summary.rate * 100:.0f} %"
        f" ({low * 100:.0f}-{high * 100:.0f} %)"
    )


def _untuned(report: TrialsReport, tuned: tuple[int, ...]) -> str:
    if not tuned:
        return ""
    first, last = tuned
    others = [r for r in report.results if not first <= r.seed <= last]
    if not others:
        return "-"
    part = TrialsReport(report.tree, report.scorer, report.backend, others)
    return rate_text(part.summary())


def _median(summary: TrialsSummary) -> str:
    median = summary.time_to_success_median_s
    return "-" if median is None else f"{median:.2f} s"


def _pooled(reports: Sequence[TrialsReport]) -> TrialsReport:
    first = reports[0]
    return TrialsReport(
        first.tree, first.scorer, first.backend, [r for x in reports for r in x.results]
    )


@dataclass(frozen=True)
class ClaimVerdict:
    claim: SuiteClaim
    tree: str
    measured: str
    reproduced: bool | None  # None: its tree was not run


def judge_claims(suite: Suite, done: Sequence[tuple[Row, TrialsReport]]) -> list[ClaimVerdict]:
    """Each claim against the pooled runs (all scenes) of its tree."""
    verdicts = []
    for claim in suite.claims:
        task = next(t for t in suite.tasks if t.task == claim.task)
        tree = claim.tree or task.closed_loop
        reports = [report for row, report in done if row.task == claim.task and row.tree == tree]
        if not reports or not any(r.results for r in reports):
            verdicts.append(ClaimVerdict(claim, tree, "not run", None))
            continue
        pooled = _pooled(reports)
        summary = pooled.summary()
        reproduced = True
        measured = rate_text(summary)
        if claim.rate_at_least is not None:
            reproduced &= summary.rate >= claim.rate_at_least
        if claim.rate_at_most is not None:
            reproduced &= summary.rate <= claim.rate_at_most
        if claim.failures_say is not None:
            failures = [r for r in pooled.results if not r.success]
            saying = [r for r in failures if claim.failures_say.lower() in r.detail.lower()]
            share = len(saying) / len(failures) if failures else 0.0
            measured += f"; {len(saying)} of {len(failures)} failures '{claim.failures_say}'"
            reproduced &= bool(failures) and share >= claim.failures_share
        verdicts.append(ClaimVerdict(claim, tree, measured, reproduced))
    return verdicts


def _scene_name(scene: str | None, report: TrialsReport | None) -> str:
    return scene or (report.scene if report is not None and report.scene else "")


def _tree_cells(tree: str, report: TrialsReport | None, tuned: tuple[int, ...]) -> list[str]:
    """tree, success, [untuned seeds,] time, failures; blank when not to be shown."""
    if report is None or not report.results:
        return ["", ""] + ([""] if tuned else []) + ["", ""]
    summary = report.summary()
    cells = [f"`{tree}`", rate_text(summary)]
    if tuned:
        cells.append(_untuned(report, tuned))
    return [*cells, _median(summary), failure_kinds(report)]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _wanted(claim: SuiteClaim) -> str:
    parts = []
    if claim.rate_at_least is not None:
        parts.append(f"success >= {claim.rate_at_least:.0%}")
    if claim.rate_at_most is not None:
        parts.append(f"success <= {claim.rate_at_most:.0%}")
    if claim.failures_say is not None:
        parts.append(f">= {claim.failures_share:.0%} of failures '{claim.failures_say}'")
    return ", ".join(parts) or "-"


def suite_markdown(
    suite: Suite,
    done: Sequence[tuple[Row, TrialsReport]],
    commands: Sequence[str],
    seeds: Sequence[int],
    hand: str,
    made: Sequence[str] = (),
) -> str:
    """docs/results.md: the tasks' rows side by side, then the claims. `made` says when
    and where the runs were made (`made_here()` when empty)."""
    tuned = suite.tuned_on_seeds
    row_seeds = {frozenset(r.seed for r in report.results) for _, report in done}
    partly = (
        " Not every row ran all of them: its counts say how many." if len(row_seeds) > 1 else ""
    )
    lines = [
        "# Results: every task in the simulator",
        "",
        ("Made by one command" if len(commands) == 1 else "Made by these commands")
        + f", the runs on {'; '.join(made or [made_here()])}:",
        "",
        "```sh",
        *commands,
        "```",
        "",
        f"Seeds {seed_ranges(seeds)} on {hand}. Each run is judged by its tree's scorer from"
        " the simulator's ground truth, never by the tree's own outcome; the interval is the"
        " 95 % Wilson score interval, the time to success the median over the successes." + partly,
    ]
    if tuned:
        lines.append(
            f"Seeds {tuned[0]}-{tuned[1]} are the ones to tune the trees on: the column"
            " 'untuned seeds' gives the rate on the others alone."
        )
    if suite.preface:
        lines += ["", suite.preface.strip()]
    lines += ["", "## Tasks", ""]
    untuned_header = " untuned seeds |" if tuned else ""
    lines.append(
        "| task | scene | closed loop | success (95 %) |"
        + untuned_header
        + " time to success | failures | open loop | success (95 %) | failures |"
    )
    lines.append("|---" * (9 + (1 if tuned else 0)) + "|")
    by_key = {(row.task, row.tree, row.scene): report for row, report in done}
    for task in suite.tasks:
        for scene in task.scenes or (None,):
            closed = by_key.get((task.task, task.closed_loop, scene))
            for number, twin in enumerate(task.open_loop or (None,)):
                cells = ["", ""] if number else [task.task, _scene_name(scene, closed)]
                cells += _tree_cells(task.closed_loop, closed if number == 0 else None, tuned)
                if twin is None:
                    cells += ["none", "", ""]
                else:
                    twin_report = by_key.get((task.task, twin, scene))
                    ran = twin_report is not None and bool(twin_report.results)
                    cells += [f"`{twin}`", rate_text(twin_report.summary()) if ran else "not run"]
                    cells.append(failure_kinds(twin_report) if ran else "")
                lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    if suite.claims:
        lines += [
            "",
            "## The paper's claims",
            "",
            "| claim | the paper | judged by | wanted | measured | verdict | why |",
            "|---|---|---|---|---|---|---|",
        ]
        for verdict in judge_claims(suite, done):
            word = {True: "reproduced", False: "not reproduced", None: "not measured"}
            claim = verdict.claim
            cells = [
                claim.claim,
                claim.source,
                f"`{verdict.tree}`",
                _wanted(claim),
                verdict.measured,
                f"**{word[verdict.reproduced]}**",
                claim.note,
            ]
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def seed_ranges(seeds: Sequence[int]) -> str:
    """'0-49, 60-69' for those seeds."""
    ordered = sorted(set(seeds))
    spans: list[list[int]] = []
    for seed in ordered:
        if spans and seed == spans[-1][1] + 1:
            spans[-1][1] = seed
        else:
            spans.append([seed, seed])
    return ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in spans)


def made_here() -> str:
    """When and on what the runs are being made: the date, the machine, Python."""
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return f"{now}, {platform.machine()} {_cpus()} CPUs, Python {platform.python_version()}"


def rows_to_json(done: Sequence[tuple[Row, TrialsReport]], command: str) -> dict[str, Any]:
    """What `--all --json` writes: the command, when and where, and every row's runs by
    its suite keys."""
    return {
        "command": command,
        "made": made_here(),
        "rows": [
            {"task": row.task, "suite_tree": row.tree, "suite_scene": row.scene, **report.to_json()}
            for row, report in done
        ],
    }


def rows_from_json(
    suite: Suite, files: Sequence[dict[str, Any]]
) -> tuple[list[tuple[Row, TrialsReport]], list[str], list[str]]:
    """The suite's rows from `--all --json` files, the runs of each row merged across the
    files by seed (a later file's run of a seed replaces an earlier one's); the commands
    that made them and when and where. Rows no file has are left out."""
    merged: dict[tuple[str, str, str | None], TrialsReport] = {}
    commands, made = [], []
    for data in files:
        commands.append(data.get("command", "(a run of trrg-trials --all)"))
        if data.get("made") and data["made"] not in made:
            made.append(data["made"])
        for item in data["rows"]:
            key = (item["task"], item["suite_tree"], item["suite_scene"])
            report = report_from_json(item)
            if key in merged:
                by_seed = {r.seed: r for r in merged[key].results}
                by_seed.update({r.seed: r for r in report.results})
                report.results = [by_seed[seed] for seed in sorted(by_seed)]
            merged[key] = report
    done = [
        (row, merged[(row.task, row.tree, row.scene)])
        for row in suite_rows(suite)
        if (row.task, row.tree, row.scene) in merged
    ]
    return done, commands, made


def _cpus() -> int:
    import os

    return os.cpu_count() or 1
