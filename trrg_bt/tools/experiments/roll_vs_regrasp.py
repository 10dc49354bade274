"""`trrg-experiment roll-vs-regrasp`: the paper's Fig. 6A experiment on the simulator.

The prism standing on the table is turned about its vertical axis in four conditions,
one tree each (`trees/roll_vs_regrasp/`): regrasping (grip, turn the wrist 0.3 rad, let
go, turn back) and rolling (roller axes vertical), each open loop and closed loop on the
felt contact location; a fifth, not in the paper, rolls with the closed loop's grip
adjustment but without touch, to tell what touch adds. Every condition runs over the same
seeds on the trials' engines; the `prism_turn` scorer records v_s (finger A's horizontal
contact offset, as the tree feels it) over time, and from ground truth the prism's turn
before it was lost and how far it got from the rollers' midpoint. The command
writes the runs (JSON), a table of revolutions before loss (markdown) and a plot of v_s
against time, one panel per condition, runs overlaid (PNG; needs matplotlib, the `plot`
extra).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trrg_bt.errors import UsageError, did_you_mean
from trrg_bt.hooks.manager import Plugins
from trrg_bt.runtime.launch import LaunchOptions
from trrg_bt.runtime.runner import EXIT_FAULT, EXIT_SUCCESS
from trrg_bt.tools.trials import TrialResult, run_trials_of

TREES_DIR = Path(__file__).resolve().parents[3] / "trees" / "roll_vs_regrasp"
DEFAULT_OUT = Path("experiments") / "roll_vs_regrasp"
TABLE_FILE = "roll_vs_regrasp.md"
RUNS_FILE = "roll_vs_regrasp.json"
PLOT_FILE = "roll_vs_regrasp.png"
DEFAULT_DURATION_S = 16.0  # of turning: 2.5 revolutions of rolling (the paper's figure), 7 regrasps
DURATION_KEY = "turn_duration_s"  # every condition's tree turns for this long
SET_UP_S = 30.0  # run time beyond the turning a run may take (pivots, first grip) before it is cut


@dataclass(frozen=True)
class Condition:
    """One condition, the tree that runs it, and what the paper found (`paper_claim` None:
    a condition the paper did not run; `paper_lost_after_rev`: it lost the prism after
    about this many revolutions; None: it never lost it)."""

    name: str
    label: str
    tree: str
    paper_claim: str | None
    paper_lost_after_rev: float | None

    def claim_text(self) -> str:
        return self.paper_claim if self.paper_claim is not None else "not run"


CONDITIONS = (
    Condition(
        "regrasp_open_loop",
        "Regrasp open-loop",
        "regrasp_open_loop.yaml",
        "lost within 0.25 revolutions",
        0.25,
    ),
    Condition(
        "regrasp_closed_loop",
        "Regrasp closed-loop",
        "regrasp_closed_loop.yaml",
        "stable (never lost)",
        None,
    ),
    Condition(
        "roll_open_loop",
        "Roll open-loop",
        "roll_open_loop.yaml",
        "lost after 2.5 revolutions",
        2.5,
    ),
    Condition(
        "roll_closed_loop", "Roll closed-loop", "roll_closed_loop.yaml", "stable (never lost)", None
    ),
    Condition(
        "roll_centred_no_touch",
        "Roll, pinch centred, no touch",
        "roll_centred_no_touch.yaml",
        None,
        None,
    ),
)
CONDITION_NAMES = tuple(c.name for c in CONDITIONS)


@dataclass
class ConditionRuns:
    """Every seed's run of one condition, as the trials returned them."""

    condition: Condition
    results: list[TrialResult] = field(default_factory=list)

    def recorded(self) -> list[TrialResult]:
        """The runs the scorer recorded (a run that broke has nothing to show)."""
        return [r for r in self.results if r.data is not None]

    def revolutions(self) -> list[float]:
        """Per recorded run: revolutions before the loss (all of them if it was held)."""
        return [float(r.data["revolutions"]) for r in self.recorded()]

    def largest_off_centre_mm(self) -> list[float]:
        """Per recorded run: how far the prism's centre got from the rollers' midpoint
        until it was lost (or the run ended)."""
        largest = []
        for r in self.recorded():
            lost_s = r.data["lost_s"]
            offsets = [
                off
                for t, off in zip(r.data["time_s"], r.data.get("off_centre_mm", ()), strict=False)
                if (lost_s is None or t <= lost_s) and not math.isnan(off)
            ]
            if offsets:
                largest.append(max(offsets))
        return largest

    def lost(self) -> int:
        return sum(r.data["lost_s"] is not None for r in self.recorded())

    def as_paper_says(self) -> int | None:
        """Runs whose ending matches the paper's: lost where it lost the prism, held where
        it held it (None: the paper did not run this condition)."""
        if self.condition.paper_claim is None:
            return None
        paper_lost = self.condition.paper_lost_after_rev is not None
        return sum((r.data["lost_s"] is not None) == paper_lost for r in self.recorded())


def spread_text(values: Sequence[float], digits: int = 2) -> tuple[str, str]:
    """(median (min-max), mean +- s.d.) of revolutions (or millimetres), for the table."""
    if not values:
        return "-", "-"
    median = statistics.median(values)
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return (
        f"{median:.{digits}f} ({min(values):.{digits}f}-{max(values):.{digits}f})",
        f"{statistics.fmean(values):.{digits}f} ± {sd:.{digits}f}",
    )


def table_markdown(runs: Sequence[ConditionRuns]) -> str:
    """The revolutions-before-loss table, one row per condition, next to the paper's."""
    lines = [
        "| condition | paper | runs | lost | revolutions before loss, median (min-max)"
        " | mean ± s.d. | farthest off centre (mm), median (min-max) | ending as the paper's |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for condition_runs in runs:
        recorded = condition_runs.recorded()
        median, mean = spread_text(condition_runs.revolutions())
        farthest, _ = spread_text(condition_runs.largest_off_centre_mm(), digits=1)
        n = len(recorded)
        broke = len(condition_runs.results) - n
        runs_text = f"{n}" + (f" ({broke} broke)" if broke else "")
        as_paper = condition_runs.as_paper_says()
        agree = f"{as_paper}/{n}" if n and as_paper is not None else "-"
        lines.append(
            f"| {condition_runs.condition.label} | {condition_runs.condition.claim_text()}"
            f" | {runs_text} | {condition_runs.lost()}/{n} | {median} | {mean} | {farthest}"
            f" | {agree} |"
        )
    return "\n".join(lines) + "\n"


def runs_json(runs: Sequence[ConditionRuns], seeds: Sequence[int]) -> dict[str, Any]:
    """Everything recorded, per condition and seed (NaN v_s, no contact, as null)."""
    conditions = {}
    for condition_runs in runs:
        trials = []
        for result in condition_runs.results:
            data = dict(result.data or {})
            for key in ("v_s_mm", "off_centre_mm"):
                if key in data:
                    data[key] = [None if math.isnan(v) else v for v in data[key]]
            trials.append(
                {
                    "seed": result.seed,
                    "outcome": result.outcome,
                    "detail": result.detail,
                    "error": result.error,
                    **data,
                }
            )
        conditions[condition_runs.condition.name] = {
            "tree": condition_runs.condition.tree,
            "paper": condition_runs.condition.paper_claim,  # null: not run in the paper
            "trials": trials,
        }
    return {"experiment": "roll-vs-regrasp", "seeds": list(seeds), "conditions": conditions}


def write_plot(runs: Sequence[ConditionRuns], path: Path) -> bool:
    """v_s against time, one panel per condition, every run overlaid, its loss marked.

    Returns False (nothing written) when matplotlib is not installed.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    figure, axes = plt.subplots(
        len(runs), 1, figsize=(8, 2.2 * len(runs)), sharex=True, squeeze=False
    )
    for ax, condition_runs in zip(axes[:, 0], runs, strict=True):
        for result in condition_runs.recorded():
            data = result.data
            (line,) = ax.plot(data["time_s"], data["v_s_mm"], lw=0.8, label=f"seed {result.seed}")
            if data["lost_s"] is not None:
                ax.axvline(data["lost_s"], color=line.get_color(), ls=":", lw=0.8)
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_title(
            f"{condition_runs.condition.label} (paper: {condition_runs.condition.claim_text()})",
            fontsize=9,
        )
        ax.set_ylabel("v_s (mm)")
    axes[-1, 0].set_xlabel("time (s); dotted: the prism lost")
    if runs and len(runs[0].recorded()) <= 8:
        axes[0, 0].legend(fontsize=7, loc="upper right", ncol=4)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return True


def chosen_conditions(text: str | None) -> list[Condition]:
    """The conditions named in a comma-separated list (None: all of them, in order)."""
    if text is None:
        return list(CONDITIONS)
    by_name = {c.name: c for c in CONDITIONS}
    chosen = []
    for name in (part.strip() for part in text.split(",")):
        if name not in by_name:
            hint = did_you_mean(name, by_name)
            raise UsageError(
                f"unknown condition '{name}'{hint}; the conditions are {', '.join(by_name)}"
            )
        if by_name[name] not in chosen:
            chosen.append(by_name[name])
    return chosen


def run_conditions(
    conditions: Sequence[Condition],
    seeds: Sequence[int],
    workers: int = 1,
    duration_s: float = DEFAULT_DURATION_S,
    trees_dir: Path = TREES_DIR,
    plugins: Plugins | None = None,
    on_result: Callable[[Condition, TrialResult], None] | None = None,
) -> list[ConditionRuns]:
    """Every condition over `seeds`, on `workers` local processes, each turning the prism
    for `duration_s`; a run that overstays that by `SET_UP_S` is cut and judged on what
    happened until then.

    Raises:
        UsageError, TreeErrors: a missing or bad tree, before its runs start.
    """
    runs = []
    for condition in conditions:
        tree = trees_dir / condition.tree
        if not tree.is_file():
            raise UsageError(f"condition '{condition.name}': tree file '{tree}' not found")
        options = LaunchOptions(
            tree=tree, timeout_s=duration_s + SET_UP_S, sets={DURATION_KEY: duration_s}
        )
        report = run_trials_of(
            options,
            seeds,
            workers=workers,
            plugins=plugins,
            on_result=(lambda r, c=condition: on_result(c, r)) if on_result else None,
        )
        runs.append(ConditionRuns(condition, list(report.results)))
    return runs


class RollVsRegrasp:
    """The registered experiment: options, then runs, table, plot and JSON."""

    doc = "the paper's Fig. 6A: rolling vs regrasping the prism, with and without touch"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--seeds", type=int, default=5, help="how many seeds per condition")
        parser.add_argument("--first-seed", type=int, default=0, help="seeds S..S+N-1 (default 0)")
        parser.add_argument(
            "--workers", type=int, default=1, help="worker processes on this machine"
        )
        parser.add_argument(
            "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})"
        )
        parser.add_argument(
            "--conditions",
            help=f"comma-separated subset of {', '.join(CONDITION_NAMES)} (default: all)",
        )
        parser.add_argument(
            "--duration-s",
            type=float,
            default=DEFAULT_DURATION_S,
            help=f"how long each run turns the prism (default {DEFAULT_DURATION_S:g} s)",
        )
        parser.add_argument(
            "--trees", type=Path, default=TREES_DIR, help="folder of the conditions' trees"
        )

    def run(self, args: argparse.Namespace, plugins: Plugins) -> int:
        if args.seeds < 1:
            raise UsageError(f"--seeds must be 1 or more, got {args.seeds}")
        if args.first_seed < 0:
            raise UsageError(f"--first-seed must be 0 or more, got {args.first_seed}")
        if args.workers < 1:
            raise UsageError(f"--workers must be 1 or more, got {args.workers}")
        if not (args.duration_s > 0 and math.isfinite(args.duration_s)):
            raise UsageError(f"--duration-s must be a positive number, got {args.duration_s:g}")
        if not args.trees.is_dir():
            raise UsageError(f"--trees: '{args.trees}' is not a folder of trees")
        if args.out.exists() and not args.out.is_dir():
            raise UsageError(f"--out: '{args.out}' exists and is not a folder")
        conditions = chosen_conditions(args.conditions)
        seeds = list(range(args.first_seed, args.first_seed + args.seeds))

        def show(condition: Condition, result: TrialResult) -> None:
            print(f"{condition.name:<20} seed {result.seed:>3}: {result.detail}", flush=True)

        runs = run_conditions(
            conditions, seeds, args.workers, args.duration_s, args.trees, plugins, show
        )
        args.out.mkdir(parents=True, exist_ok=True)
        table = table_markdown(runs)
        (args.out / TABLE_FILE).write_text(table)
        (args.out / RUNS_FILE).write_text(json.dumps(runs_json(runs, seeds), indent=1))
        print()
        print(table, end="")
        print(f"\nwrote {args.out / TABLE_FILE} and {args.out / RUNS_FILE}")
        if write_plot(runs, args.out / PLOT_FILE):
            print(f"wrote {args.out / PLOT_FILE}")
        else:
            print("no plot: matplotlib is not installed (pip install 'trrg-bt[plot]')")
        broke = sum(len(r.results) - len(r.recorded()) for r in runs)
        if broke:
            print(f"{broke} run(s) broke: see their detail in {args.out / RUNS_FILE}")
            return EXIT_FAULT
        return EXIT_SUCCESS


EXPERIMENT = RollVsRegrasp()
