"""One trial: a seed's run through `launch`, judged by the scorer, as plain data that
crosses process (and machine) lines."""

from __future__ import annotations

import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trrg_bt.errors import TreeError, TreeErrors, UsageError, did_you_mean
from trrg_bt.hooks.manager import Plugins, load_plugins
from trrg_bt.runtime.launch import LaunchOptions, hand_build, launch
from trrg_bt.runtime.scoring import Scorer, ScorerFactory
from trrg_bt.tools.trials.results import CRASH, TrialResult

DEFAULT_TIMEOUT_S = 120.0  # run time; a trial that hangs must not stall the batch


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs for one run (plain data: it crosses process lines)."""

    options: LaunchOptions  # the seed's run; the tree's path absolute
    scorer: str
    index: int = 0  # its place in the batch: results are handed on in this order
    record_path: str | None = None  # a rerun recording of the run, kept if it fails
    also_scorers: tuple[str, ...] = ()  # more scorers judging the same run (TrialResult.also)


def resolve_scorer(plugins: Plugins, tree, name: str | None = None) -> str:
    """The scorer to use: `name` (from --scorer) or the tree file's `scorer:` key.

    Raises:
        UsageError: `name` is unknown, or neither names a scorer.
        TreeErrors: the tree file's scorer is unknown (at its file:line:col).
    """
    known = ", ".join(plugins.scorers.names()) or "none"
    if name is not None:
        if name not in plugins.scorers:
            hint = did_you_mean(name, plugins.scorers)
            raise UsageError(f"unknown scorer '{name}'{hint}; installed: {known}")
        return name
    if tree.scorer is None:
        raise UsageError(
            f"{tree.source or 'the tree'} names no scorer: add a top-level 'scorer:' key or"
            f" give --scorer (installed: {known})"
        )
    if tree.scorer not in plugins.scorers:
        hint = did_you_mean(tree.scorer, plugins.scorers)
        message = f"unknown scorer '{tree.scorer}'{hint}; installed: {known}"
        raise TreeErrors([TreeError(tree.scorer_loc, message)])
    return tree.scorer


def run_trial(job: TrialJob, plugins: Plugins | None = None) -> TrialResult:
    """One seed's run through `launch`, the scorer watching it; with `job.record_path`,
    recorded there, and the recording kept only if the scorer finds a failure.

    Raises:
        UsageError, TreeErrors: bad input (the scorer cannot judge this backend, ...).
    """
    plugins = plugins or load_plugins()
    observers: list[Any] = []
    if job.record_path is not None:
        from trrg_bt.tools.recorder import RerunRecorder

        observers.append(RerunRecorder(job.record_path))
    trial = _judged_run(job, plugins, observers)
    if job.record_path is not None and trial.success:
        Path(job.record_path).unlink(missing_ok=True)
    return trial


def _judged_run(job: TrialJob, plugins: Plugins, observers: list[Any]) -> TrialResult:
    watches = [_ScoredRun(name, plugins.scorers[name]) for name in (job.scorer, *job.also_scorers)]
    seed = job.options.seed
    try:
        result = launch(job.options, [*watches, *observers], plugins)
    except (UsageError, TreeErrors):
        raise
    except Exception as error:
        return _crashed(seed, error)
    for watch in watches:
        if isinstance(watch.error, UsageError):
            raise watch.error
    first, *others = [_judgement(watch, result.message) for watch in watches]
    also = {watch.name: verdict for watch, verdict in zip(watches[1:], others, strict=True)}
    return TrialResult(
        seed=seed,
        outcome=result.outcome,
        sim_time_s=result.sim_time_s,
        wall_time_s=result.wall_time_s,
        message=result.message,
        hand=watches[0].hand,
        also=also or None,
        **first,
    )


def _judgement(watch: _ScoredRun, message: str) -> dict[str, Any]:
    """One scorer's verdict on a finished run, as `TrialResult`'s fields of it."""
    if watch.scorer is None:  # the run ended before it started (a node's setup raised)
        detail = f"the run ended before the scorer saw it: {message}"
        return {"success": False, "time_to_success_s": None, "detail": detail}
    try:
        if watch.error is not None:
            raise watch.error
        verdict = watch.scorer.verdict()
    except Exception as error:
        problem = f"scorer raised {_described(error)}"
        return {"success": False, "time_to_success_s": None, "detail": problem, "error": problem}
    return {
        "success": verdict.success,
        "time_to_success_s": verdict.time_to_success_s if verdict.success else None,
        "detail": verdict.detail,
        "data": verdict.data,
    }


def _described(error: BaseException) -> str:
    """`Type: message`; a MemoryError (which comes without one) says what it means."""
    text = str(error) or ("out of memory" if isinstance(error, MemoryError) else "")
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _crashed(seed: int, error: BaseException) -> TrialResult:
    problem = _described(error)
    return TrialResult(seed, CRASH, False, None, f"trial broke: {problem}", error=problem)


class _ScoredRun:
    """Makes the scorer once the run's backend exists, then passes the run on to it; keeps
    the scorer's exception (the runner would turn it into the run's outcome)."""

    def __init__(self, name: str, factory: ScorerFactory):
        self.name = name
        self.factory = factory
        self.scorer: Scorer | None = None
        self.error: Exception | None = None
        self.hand: dict[str, Any] | None = None  # the simulated hand as built, for replays

    def on_start(self, run) -> None:
        self._guard(lambda: self._start(run))

    def _start(self, run) -> None:
        self.hand = hand_build(run.backend)
        self.scorer = self.factory(run.tree, run.backend)
        self.scorer.on_start(run)

    def on_tick(self, run) -> None:
        if self.scorer is not None and self.error is None:
            self._guard(lambda: self.scorer.on_tick(run))

    def on_end(self, run, result) -> None:
        if self.scorer is not None and self.error is None:
            try:
                self.scorer.on_end(run, result)
            except Exception as error:  # the run is over: nothing to stop
                self.error = error

    def _guard(self, call: Callable[[], None]) -> None:
        try:
            call()
        except Exception as error:
            self.error = error
            raise


def trial_reply(job: TrialJob) -> tuple[str, Any]:
    """("result", TrialResult), or ("usage", message) for bad input (TreeErrors does not
    survive pickling); anything unexpected is a crashed trial."""
    try:
        return "result", run_trial(job)
    except TreeErrors as errors:
        return "usage", "\n".join(str(e) for e in errors.errors)
    except UsageError as error:
        return "usage", str(error)
    except Exception as error:
        result = _crashed(job.options.seed, error)
        result.message = traceback.format_exc(limit=5)
        return "result", result
