"""trrg-trials: run a tree over many randomised seeds and score every run.

Each run is judged by a scorer (a plugin's, named by the tree file's `scorer:` key or
`--scorer`) from the simulator's ground truth, never from the tree's own outcome: a tree
that returns SUCCESS but drops the card is a failure. The report gives the success rate
with its 95 % Wilson score interval and the time to success over the successes.

With more than one worker the runs go to processes started with "spawn", each loading
the plugins itself; the parent checks the input and lets the sensors calibrate once
before any worker starts, so workers never calibrate concurrently. A worker that dies
(a segfault, an abort, killed, out of memory) is recorded as a broken trial for the seed
it was running and replaced; Ctrl-C stops every worker's run in the safe stop and the
report keeps the seeds that finished.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import signal
import statistics
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from trrg_bt.errors import TreeError, TreeErrors, UsageError, did_you_mean
from trrg_bt.hooks.manager import Plugins, load_plugins
from trrg_bt.runtime.launch import LaunchOptions, launch, load_tree, make_backend, make_sensors
from trrg_bt.runtime.runner import EXIT_FAULT, EXIT_SUCCESS
from trrg_bt.runtime.scoring import Scorer, ScorerFactory
from trrg_bt.tools.cli import (
    _guarded,
    _Parser,
    _seed,
    add_launch_flags,
    launch_options,
    whole_number,
)

Z_95 = 1.959963984540054  # standard normal quantile for a two-sided 95 % interval
DEFAULT_TIMEOUT_S = 120.0  # run time; a trial that hangs must not stall the batch
CRASH = "crash"  # the outcome of a trial whose process or scorer broke
STOP_GRACE_S = 10.0  # how long stopped workers get for their safe stop before SIGKILL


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
            "summary": asdict(self.summary()),
            "trials": [asdict(r) for r in self.results],
        }


class TrialsInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped the trials; `report` holds the seeds that finished and
    `stopped` counts the runs that were ended in the safe stop."""

    def __init__(self, report: TrialsReport, planned: int, stopped: int):
        super().__init__(f"interrupted after {len(report.results)} of {planned} seeds")
        self.report = report
        self.planned = planned
        self.stopped = stopped


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs for one run (plain data: it crosses process lines)."""

    options: LaunchOptions  # the seed's run; the tree's path absolute
    scorer: str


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


def run_trials(
    tree: Path | str,
    seeds: Sequence[int],
    scorer: str | None = None,
    backend: str | None = None,
    sets: dict[str, Any] | None = None,
    workers: int = 1,
    rate_hz: float = 100.0,
    timeout_s: float | None = DEFAULT_TIMEOUT_S,
    plugins: Plugins | None = None,
    scene: str | None = None,
    on_start: Callable[[TrialsReport], None] | None = None,
    on_result: Callable[[TrialResult], None] | None = None,
) -> TrialsReport:
    """Run `tree` once per seed, each run judged by the scorer; results in seed order.

    `plugins` (tests pass extra ones) serve the checks and in-process runs; worker
    processes (`workers` > 1) load the installed plugins themselves. `on_start` is called
    with the (empty) report once the input is checked, `on_result` with each result in
    seed order, as soon as it and those before it are done.

    Raises:
        UsageError, TreeErrors: bad input, before any run starts.
    """
    options = LaunchOptions(
        tree=Path(tree),
        backend=backend,
        scene=scene,
        rate_hz=rate_hz,
        timeout_s=timeout_s,
        sets=dict(sets or {}),
    )
    return run_trials_of(options, seeds, scorer, workers, plugins, on_start, on_result)


def run_trials_of(
    options: LaunchOptions,
    seeds: Sequence[int],
    scorer: str | None = None,
    workers: int = 1,
    plugins: Plugins | None = None,
    on_start: Callable[[TrialsReport], None] | None = None,
    on_result: Callable[[TrialResult], None] | None = None,
    isolate: bool = False,
) -> TrialsReport:
    """`run_trials` for runs described as `trrg-run` describes one: each seed's run is
    `options` with that seed (`options.seed` is ignored).

    With one worker the runs are in this process unless `isolate`: then in one worker
    process, so that a run that crashes its process costs only its own seed."""
    seeds = list(seeds)
    if not seeds:
        raise UsageError("no seeds to run")
    if workers < 1:
        raise UsageError(f"workers must be 1 or more, got {workers}")
    plugins = plugins or load_plugins()
    built = load_tree(options.tree, plugins, options.sets)
    name = resolve_scorer(plugins, built, scorer)
    workers = min(workers, len(seeds))
    in_process = workers == 1 and not isolate
    scene = options.scene or built.scene
    backend_name = _prepare(
        plugins, built, name, options.backend, scene, seeds[0], options.rate_hz, not in_process
    )
    base = dataclasses.replace(
        options, tree=options.tree.resolve(), backend=backend_name, scene=scene
    )
    jobs = [TrialJob(dataclasses.replace(base, seed=s), name) for s in seeds]
    report = TrialsReport(str(options.tree), name, backend_name)
    if on_start is not None:
        on_start(report)
    emit = _InOrder(seeds, on_result)
    stopped = _Count()
    try:
        if in_process:
            for job in jobs:
                result = run_trial(job, plugins)
                if result.outcome == "aborted":  # Ctrl-C or SIGTERM: stop the batch
                    stopped.add()
                    raise KeyboardInterrupt(result.message)
                emit.add(result)
        else:
            _run_pool(jobs, workers, emit, stopped)
    except KeyboardInterrupt as interrupt:
        emit.flush()
        report.results = emit.results()
        raise TrialsInterrupted(report, len(seeds), stopped.count) from interrupt
    report.results = emit.results()
    return report


def _prepare(
    plugins: Plugins,
    tree,
    scorer: str,
    backend_name: str | None,
    scene: str | None,
    seed: int,
    rate_hz: float,
    calibrate: bool,
) -> str:
    """Check the scorer can judge this backend (its factory raises UsageError if not) and,
    for parallel runs, build the tree's sensors once here: a self-calibrating backend
    calibrates now, in one process, and the workers find the files made."""
    backend = make_backend(plugins, backend_name, scene, seed, rate_hz)
    try:
        plugins.scorers[scorer](tree, backend)
        if calibrate:
            for sensor in make_sensors(plugins, backend, tree):
                sensor.close()
    finally:
        backend.close()
    return backend.name


def run_trial(job: TrialJob, plugins: Plugins | None = None) -> TrialResult:
    """One seed's run through `launch`, the scorer watching it.

    Raises:
        UsageError, TreeErrors: bad input (the scorer cannot judge this backend, ...).
    """
    plugins = plugins or load_plugins()
    watch = _ScoredRun(job.scorer, plugins.scorers[job.scorer])
    seed = job.options.seed
    try:
        result = launch(job.options, [watch], plugins)
    except (UsageError, TreeErrors):
        raise
    except Exception as error:
        return _crashed(seed, error)
    if isinstance(watch.error, UsageError):
        raise watch.error
    common = {
        "seed": seed,
        "outcome": result.outcome,
        "sim_time_s": result.sim_time_s,
        "wall_time_s": result.wall_time_s,
        "message": result.message,
    }
    if watch.scorer is None:  # the run ended before it started (a node's setup raised)
        detail = f"the run ended before the scorer saw it: {result.message}"
        return TrialResult(**common, success=False, time_to_success_s=None, detail=detail)
    try:
        if watch.error is not None:
            raise watch.error
        verdict = watch.scorer.verdict()
    except Exception as error:
        problem = f"scorer raised {_described(error)}"
        return TrialResult(
            **common, success=False, time_to_success_s=None, detail=problem, error=problem
        )
    return TrialResult(
        **common,
        success=verdict.success,
        time_to_success_s=verdict.time_to_success_s if verdict.success else None,
        detail=verdict.detail,
    )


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

    def on_start(self, run) -> None:
        self._guard(lambda: self._start(run))

    def _start(self, run) -> None:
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


class _Count:
    """The runs stopped in the safe stop, counted where an interruption cannot lose it."""

    def __init__(self) -> None:
        self.count = 0

    def add(self) -> None:
        self.count += 1


# --- worker processes ----------------------------------------------------------------
def _serve(conn: Connection, parent_pid: int) -> None:
    """A worker process: trials from the parent, one at a time, until told to stop.

    Ctrl-C reaches the whole process group, so the worker leaves it to the parent, which
    stops a run with SIGTERM (the runner's safe stop). A parent gone without a word
    (killed) is noticed within a second and ends the worker the same way.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_end_with_parent, args=(parent_pid,), daemon=True).start()
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            conn.send(_trial_reply(job))
        except (BrokenPipeError, OSError):
            return


def _end_with_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGTERM)


def _trial_reply(job: TrialJob) -> tuple[str, Any]:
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


def _died(seed: int, exitcode: int | None) -> TrialResult:
    """The trial of a worker process that ended without replying."""
    if exitcode is not None and exitcode < 0:
        signum = -exitcode
        how = f"was killed by {signal.Signals(signum).name} ({signal.strsignal(signum)})"
        if signum == signal.SIGKILL:
            how += ": out of memory (the kernel's OOM killer) or kill -9"
    else:
        how = f"exited with code {exitcode}"
    problem = f"the worker process running it {how}"
    return TrialResult(seed, CRASH, False, None, f"trial broke: {problem}", error=problem)


class _Worker:
    """One worker process and the trial it is running (None: idle)."""

    def __init__(self, context: Any):
        self.conn, child_end = context.Pipe()
        self.process = context.Process(
            target=_serve, args=(child_end, os.getpid()), name="trrg-trials worker", daemon=True
        )
        self.process.start()
        child_end.close()
        self.job: TrialJob | None = None

    def give(self, job: TrialJob) -> bool:
        """Send `job`; False if the process is gone (the job did not start)."""
        try:
            self.conn.send(job)
        except (BrokenPipeError, OSError):
            return False
        self.job = job
        return True

    def close(self) -> None:
        """Free the pipe and the process handle of a worker that has ended."""
        self.conn.close()
        self.process.close()

    def reply(self) -> tuple[str, Any] | None:
        """The worker's reply if one has come, None if it has not; EOFError if it died."""
        if not self.conn.poll():
            return None
        return self.conn.recv()


def _run_pool(jobs: list[TrialJob], workers: int, emit: _InOrder, stopped: _Count) -> None:
    """Run `jobs` on `workers` processes; a process that dies costs only its own trial."""
    context = multiprocessing.get_context("spawn")
    waiting = deque(jobs)
    pool: list[_Worker] = []
    restore_sigterm = _sigterm_interrupts()
    try:
        pool = [_Worker(context) for _ in range(workers)]
        while waiting or any(w.job is not None for w in pool):
            for worker in pool:
                if worker.job is None and waiting and worker.give(waiting[0]):
                    waiting.popleft()  # (a worker dead before it took the job is replaced below)
            busy = [w for w in pool if w.job is not None]
            wait([w.conn for w in busy] + [w.process.sentinel for w in pool])
            for worker in list(pool):
                try:
                    reply = worker.reply()
                except (EOFError, OSError):
                    reply = None
                if reply is not None:
                    worker.job, (kind, payload) = None, reply
                    if kind == "usage":
                        raise UsageError(payload)
                    emit.add(payload)
                elif not worker.process.is_alive():
                    worker.process.join()
                    if worker.job is not None:
                        emit.add(_died(worker.job.options.seed, worker.process.exitcode))
                    worker.close()
                    pool.remove(worker)
                    if waiting:
                        pool.append(_Worker(context))
    finally:
        stopped.count += _stop_workers(pool, emit)
        restore_sigterm()


def _stop_workers(pool: list[_Worker], emit: _InOrder) -> int:
    """End every worker: each is told to go, and running ones get SIGTERM first (their run
    ends in the safe stop); a trial that finished meanwhile is kept. After STOP_GRACE_S the
    rest are killed. Ctrl-C is held off meanwhile. Returns the runs stopped."""
    held = _hold_ctrl_c()
    stopped = 0
    try:
        for worker in pool:
            if worker.job is not None and worker.process.is_alive():
                worker.process.terminate()
            try:
                worker.conn.send(None)  # read once the stopped run has replied
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + STOP_GRACE_S
        for worker in pool:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            if worker.job is not None:
                try:
                    reply = worker.reply()
                except (EOFError, OSError):
                    reply = None
                if reply is not None and reply[0] == "result" and reply[1].outcome != "aborted":
                    emit.add(reply[1])
                else:
                    stopped += 1
            worker.close()
    finally:
        held()
    return stopped


def _sigterm_interrupts() -> Callable[[], None]:
    """SIGTERM stops the trials as Ctrl-C does (main thread only); returns the undo."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def interrupt(signum, frame):
        raise KeyboardInterrupt("terminated (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, interrupt)
    return lambda: signal.signal(signal.SIGTERM, previous)


def _hold_ctrl_c() -> Callable[[], None]:
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    return lambda: signal.signal(signal.SIGINT, previous)


class _InOrder:
    """Collects results and hands them on in seed order as soon as the prefix is done."""

    def __init__(self, seeds: Sequence[int], on_result: Callable[[TrialResult], None] | None):
        self.order = list(seeds)
        self.on_result = on_result
        self.done: dict[int, TrialResult] = {}
        self.next = 0

    def add(self, result: TrialResult) -> None:
        self.done[result.seed] = result
        while self.next < len(self.order) and self.order[self.next] in self.done:
            if self.on_result is not None:
                self.on_result(self.done[self.order[self.next]])
            self.next += 1

    def flush(self) -> None:
        """Hand on the results still held back behind a seed that will not come."""
        if self.on_result is not None:
            for seed in self.order[self.next :]:
                if seed in self.done:
                    self.on_result(self.done[seed])
        self.next = len(self.order)

    def results(self) -> list[TrialResult]:
        return [self.done[seed] for seed in self.order if seed in self.done]


# --- output --------------------------------------------------------------------------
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


def format_summary(summary: TrialsSummary) -> list[str]:
    low, high = summary.interval_95
    lines = [
        f"success rate: {summary.successes}/{summary.trials} = {summary.rate:.0%}"
        f" (95% Wilson interval {low:.0%} to {high:.0%})"
    ]
    if summary.time_to_success_median_s is None:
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


# --- trrg-trials ---------------------------------------------------------------------
def _count(what: str) -> Callable[[str], int]:
    return whole_number(1, f"expected 1 or more {what}, got {{value}}")


@_guarded
def trials_main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(
        prog="trrg-trials",
        description="Run a tree over N randomised seeds and score each run from the"
        " simulator's ground truth: success rate (95% Wilson interval) and time to success.",
    )
    add_launch_flags(parser, timeout_s=DEFAULT_TIMEOUT_S)
    parser.add_argument(
        "--seeds", type=_count("seeds"), required=True, metavar="N", help="number of seeds to run"
    )
    parser.add_argument(
        "--first-seed", type=_seed, default=0, metavar="S", help="seeds S..S+N-1 (default 0)"
    )
    parser.add_argument(
        "--workers",
        type=_count("workers"),
        default=1,
        metavar="K",
        help="runs in parallel, one process each (default 1)",
    )
    parser.add_argument("--scorer", help="scorer to judge runs with (default: the tree's 'scorer')")
    parser.add_argument("--json", metavar="FILE", help="write the per-seed results as JSON")
    args = parser.parse_args(argv)
    options = launch_options(args, args.first_seed)
    json_path = Path(args.json) if args.json else None
    if json_path is not None and not json_path.parent.is_dir():
        raise UsageError(f"--json: directory '{json_path.parent}' does not exist")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    workers = min(args.workers, len(seeds))

    def start(report: TrialsReport) -> None:
        print(
            f"trrg-trials {args.tree}: seeds {seeds[0]}..{seeds[-1]} on backend"
            f" '{report.backend}', scorer '{report.scorer}',"
            f" {workers} worker{'s' if workers != 1 else ''}"
        )
        print(TABLE_HEADER, flush=True)

    try:
        report = run_trials_of(
            options,
            seeds,
            scorer=args.scorer,
            workers=workers,
            on_start=start,
            on_result=lambda result: print(format_result(result), flush=True),
            isolate=True,  # a run that crashes its process must not end the command
        )
    except TrialsInterrupted as interrupted:
        report = interrupted.report
        print(
            f"interrupted: {len(report.results)} of {interrupted.planned} seeds done,"
            f" {interrupted.stopped} run{'s' if interrupted.stopped != 1 else ''} in progress"
            " stopped in the safe stop"
        )
        if report.results:
            for line in format_summary(report.summary()):
                print(line)
        sys.stdout.flush()
        return EXIT_FAULT
    summary = report.summary()
    for line in format_summary(summary):
        print(line)
    if json_path is not None:
        json_path.write_text(json.dumps(report.to_json(), indent=2) + "\n")
        print(f"results written to {json_path}")
    sys.stdout.flush()
    return EXIT_FAULT if summary.errors else EXIT_SUCCESS
