"""What trials report: each seed's result, the success rate with its Wilson interval, and
the lines `trrg-trials` prints."""

from __future__ import annotations

import math
import statistics
from dataclasses import asdict, dataclass, field, replace
from typing import Any

Z_95 = 1.959963984540054  # standard normal quantile for a two-sided 95 % interval
CRASH = "crash"  # the outcome of a trial whose process or scorer broke


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval for a success rate of `successes` out of `n`.

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0/n or n/n.
    """
    if n < 1:
        raise ValueError(f"a rate needs at least one trial, got n={n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be between 0 and n={n}, got {successes}")
    p = successes / n
    z2 = z * z
    denominator = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denominator
    # at 0/n and n/n one bound is exactly 0 or 1; keep rounding from leaving [0, 1]
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


@dataclass
class TrialResult:
    """One seed's run: what the tree said and what the scorer found."""

    seed: int
    outcome: str  # the tree's: success | failure | timeout | aborted | fault | error | crash
    success: bool  # the scorer's verdict
    time_to_success_s: float | None
    detail: str  # the scorer's reason (or what broke)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    message: str = ""  # the run's own message (failing node, fault)
    error: str | None = None  # the trial itself broke (worker or scorer): not a verdict
    data: dict[str, Any] | None = None  # what the scorer recorded (`Verdict.data`)
    hand: dict[str, Any] | None = None  # the simulated hand's build errors and pokes
    # the verdicts of more scorers on the same run, by name: success, time_to_success_s,
    # detail and data (and error, if the scorer broke); `judged_by` makes their reports
    also: dict[str, dict[str, Any]] | None = None


@dataclass(frozen=True)
class TrialsSummary:
    trials: int
    successes: int
    rate: float
    interval_95: tuple[float, float]  # Wilson score interval of the rate
    time_to_success_median_s: float | None
    time_to_success_min_s: float | None
    time_to_success_max_s: float | None
    tree_successes: int  # runs the tree itself called a success
    overruled_seeds: tuple[int, ...]  # the tree said success, the scorer did not
    errors: int  # trials that broke (see TrialResult.error)


@dataclass
class TrialsReport:
    tree: str
    scorer: str
    backend: str
    results: list[TrialResult] = field(default_factory=list)
    sets: dict[str, Any] = field(default_factory=dict)  # a sweep's setting; {} otherwise
    scene: str | None = None  # the scene the runs were set up in

    def summary(self) -> TrialsSummary:
        n = len(self.results)
        successes = sum(r.success for r in self.results)
        times = [
            r.time_to_success_s
            for r in self.results
            if r.success and r.time_to_success_s is not None
        ]
        return TrialsSummary(
            trials=n,
            successes=successes,
            rate=successes / n if n else 0.0,
            interval_95=wilson_interval(successes, n) if n else (0.0, 1.0),
            time_to_success_median_s=statistics.median(times) if times else None,
            time_to_success_min_s=min(times) if times else None,
            time_to_success_max_s=max(times) if times else None,
            tree_successes=sum(r.outcome == "success" for r in self.results),
            overruled_seeds=tuple(
                r.seed for r in self.results if r.outcome == "success" and not r.success
            ),
            errors=sum(r.error is not None for r in self.results),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "tree": self.tree,
            "scorer": self.scorer,
            "backend": self.backend,
            "scene": self.scene,
            "sets": self.sets,
            "summary": asdict(self.summary()),
            "trials": [asdict(r) for r in self.results],
        }


def judged_by(report: TrialsReport, scorer: str) -> TrialsReport:
    """The report's runs as `scorer` judged them: its own scorer's, or one of those that
    judged the same runs as well (`TrialResult.also`). A run that broke before any scorer
    saw it is as broken in each.

    Raises:
        ValueError: a run that did not break has no verdict of `scorer`.
    """
    results = []
    for result in report.results:
        if scorer == report.scorer or (result.error is not None and not result.also):
            results.append(replace(result, also=None))
            continue
        verdict = (result.also or {}).get(scorer)
        if verdict is None:
            raise ValueError(f"seed {result.seed}'s run was not judged by scorer '{scorer}'")
        judged = {"time_to_success_s": None, "data": None, "error": None, **verdict}
        results.append(replace(result, also=None, **judged))
    return TrialsReport(
        report.tree, scorer, report.backend, results, dict(report.sets), report.scene
    )


def report_from_json(data: dict[str, Any]) -> TrialsReport:
    """A report as `TrialsReport.to_json` wrote it (the summary is worked out again)."""
    return TrialsReport(
        data["tree"],
        data["scorer"],
        data["backend"],
        [TrialResult(**trial) for trial in data["trials"]],
        dict(data.get("sets") or {}),
        data.get("scene"),
    )


class TrialsInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped the trials; `reports` (one per setting; `report` is the
    first) hold the runs that finished and `stopped` counts the runs that were ended in the
    safe stop, of `planned` runs in all."""

    def __init__(self, reports: list[TrialsReport], planned: int, stopped: int):
        done = sum(len(r.results) for r in reports)
        runs = "seeds" if len(reports) == 1 else "runs"  # a sweep runs every seed per setting
        super().__init__(f"interrupted after {done} of {planned} {runs}")
        self.reports = reports
        self.report = reports[0]
        self.done = done
        self.planned = planned
        self.stopped = stopped


TABLE_HEADER = f"{'seed':>6}  {'tree':<8} {'scorer':<8} {'sim s':>6} {'wall s':>7}  detail"


def format_result(result: TrialResult) -> str:
    """One seed's line under `TABLE_HEADER`."""
    verdict = "success" if result.success else "failure"
    detail = result.detail
    if result.success and result.time_to_success_s is not None:
        detail = f"{detail} from {result.time_to_success_s:.2f} s"
    return (
        f"{result.seed:>6}  {result.outcome:<8} {verdict:<8} {result.sim_time_s:>6.2f}"
        f" {result.wall_time_s:>7.1f}  {detail}"
    )


def format_hand_build(build: dict[str, Any]) -> str:
    """One line for a simulated hand's build (`launch.hand_build`): per finger A/B."""

    def pair(key: str, digits: int) -> str:
        return "/".join(f"{v:+.{digits}f}" for v in build[key])

    scale = "/".join(f"{(v - 1) * 100:+.2f}" for v in build["roller_motion_scale"])
    pokes = build.get("pokes", [])
    return (
        f"hand A/B: pivot zero {pair('pivot_zero_error_deg', 2)} deg,"
        f" roller radius {pair('roller_radius_error_mm', 3)} mm, roller motion {scale} %,"
        f" base zero {pair('grip_zero_error_mm', 3)} mm, backlash"
        f" {build['backlash_deg']:.2f} deg; {len(pokes)} poke{'s' if len(pokes) != 1 else ''}"
    )


def format_summary(summary: TrialsSummary) -> list[str]:
    low, high = summary.interval_95
    lines = [
        f"success rate: {summary.successes}/{summary.trials} = {summary.rate:.0%}"
        f" (95% Wilson interval {low:.0%} to {high:.0%})"
    ]
    if summary.time_to_success_median_s is None and summary.successes:
        noun = "success" if summary.successes == 1 else "successes"
        lines.append(
            f"time to success: not timed ({summary.successes} {noun}; the scorer gives no time)"
        )
    elif summary.time_to_success_median_s is None:
        lines.append("time to success: no successes")
    else:
        noun = "success" if summary.successes == 1 else "successes"
        lines.append(
            f"time to success: median {summary.time_to_success_median_s:.2f} s,"
            f" range {summary.time_to_success_min_s:.2f} to {summary.time_to_success_max_s:.2f} s"
            f" ({summary.successes} {noun})"
        )
    if summary.overruled_seeds:
        seeds = ", ".join(str(s) for s in summary.overruled_seeds)
        lines.append(
            f"the tree said success in {summary.tree_successes}/{summary.trials} runs;"
            f" the scorer overruled it for seed {seeds}"
        )
    if summary.errors:
        lines.append(f"{summary.errors} trial(s) broke: see their detail")
    return lines
