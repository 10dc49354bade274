"""A batch of trials: the input checked and the sensors calibrated once, then every
(setting, seed) run on the chosen engine, the results handed on in batch order."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trrg_bt.errors import UsageError
from trrg_bt.hooks.manager import Plugins, load_plugins
from trrg_bt.runtime.launch import LaunchOptions, load_tree, make_backend, make_sensors
from trrg_bt.tools.trials.ordering import Counter, Emit
from trrg_bt.tools.trials.results import TrialResult, TrialsInterrupted, TrialsReport
from trrg_bt.tools.trials.runs import DEFAULT_TIMEOUT_S, TrialJob, resolve_scorer, run_trial

ENGINES = ("local", "ray")


@dataclass(frozen=True)
class Engine:
    """Where the runs go. "local": this process (one worker, unless `isolate`) or a pool of
    `workers` processes on this machine; "ray": one Ray task per run, on the cluster at
    `address` (None: a Ray instance started on this machine)."""

    name: str = "local"
    workers: int = 1
    isolate: bool = False
    address: str | None = None

    def __post_init__(self) -> None:
        if self.name not in ENGINES:
            raise UsageError(f"unknown engine '{self.name}': the engines are {', '.join(ENGINES)}")
        if self.workers < 1:
            raise UsageError(f"workers must be 1 or more, got {self.workers}")

    def describe(self, runs: int) -> str:
        if self.name == "ray":
            return f"Ray at {self.address}" if self.address else "a local Ray instance"
        workers = min(self.workers, runs)
        return f"{workers} worker{'s' if workers != 1 else ''}"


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
    engine: str = "local",
    address: str | None = None,
) -> TrialsReport:
    """Run `tree` once per seed, each run judged by the scorer; results in seed order.

    `plugins` (tests pass extra ones) serve the checks and in-process runs; worker
    processes and Ray tasks load the installed plugins themselves. `on_start` is called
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
    return run_trials_of(
        options,
        seeds,
        scorer,
        workers,
        plugins,
        on_start,
        on_result,
        engine=engine,
        address=address,
    )


def run_trials_of(
    options: LaunchOptions,
    seeds: Sequence[int],
    scorer: str | None = None,
    workers: int = 1,
    plugins: Plugins | None = None,
    on_start: Callable[[TrialsReport], None] | None = None,
    on_result: Callable[[TrialResult], None] | None = None,
    isolate: bool = False,
    engine: str = "local",
    address: str | None = None,
) -> TrialsReport:
    """`run_trials` for runs described as `trrg-run` describes one: each seed's run is
    `options` with that seed (`options.seed` is ignored).

    With one local worker the runs are in this process unless `isolate`: then in one
    worker process, so that a run that crashes its process costs only its own seed."""
    (report,) = run_sweep(
        options,
        seeds,
        [{}],
        scorer,
        Engine(engine, workers, isolate, address),
        plugins,
        on_start=(lambda reports: on_start(reports[0])) if on_start else None,
        on_result=(lambda _report, result: on_result(result)) if on_result else None,
    )
    return report


def run_sweep(
    options: LaunchOptions,
    seeds: Sequence[int],
    settings: Sequence[Mapping[str, Any]],
    scorer: str | None = None,
    engine: Engine = Engine(),
    plugins: Plugins | None = None,
    on_start: Callable[[list[TrialsReport]], None] | None = None,
    on_result: Callable[[TrialsReport, TrialResult], None] | None = None,
    record_failures: Path | None = None,
    also_scorers: Sequence[str | None] = (),
) -> list[TrialsReport]:
    """Every seed under every setting (blackboard values on top of `options.sets`): one
    report per setting, in the order given. Each setting is checked against the tree
    before any run starts. With `record_failures` (a folder), every run is recorded there
    (`seed_<n>.rrd`; in a sweep `setting_<k>_seed_<n>.rrd`) and the recording is kept if
    the run failed. `also_scorers` (None: the tree's own) judge the same runs as well:
    `results.judged_by` gives their reports.

    Raises:
        UsageError, TreeErrors: bad input, before any run starts.
        TrialsInterrupted: Ctrl-C or SIGTERM; it holds the reports of the runs done.
    """
    seeds = list(seeds)
    if not seeds:
        raise UsageError("no seeds to run")
    if not settings:
        raise UsageError("no settings to run")
    plugins = plugins or load_plugins()
    chosen = [{**options.sets, **setting} for setting in settings]
    built = [load_tree(options.tree, plugins, sets) for sets in chosen]
    name = resolve_scorer(plugins, built[0], scorer)
    others = [resolve_scorer(plugins, built[0], other) for other in also_scorers]
    also = tuple(dict.fromkeys(other for other in others if other != name))
    runs = len(seeds) * len(settings)
    in_process = engine.name == "local" and min(engine.workers, runs) == 1 and not engine.isolate
    scene = options.scene or built[0].scene
    backend_name = _prepare(
        plugins,
        built[0],
        (name, *also),
        options.backend,
        scene,
        seeds[0],
        options.rate_hz,
        not in_process,
    )
    base = dataclasses.replace(
        options, tree=options.tree.resolve(), backend=backend_name, scene=scene
    )
    jobs: list[TrialJob] = []
    reports: list[TrialsReport] = []
    report_of: list[TrialsReport] = []  # per job
    for number, (setting, sets) in enumerate(zip(settings, chosen, strict=True)):
        reports.append(
            TrialsReport(str(options.tree), name, backend_name, sets=dict(setting), scene=scene)
        )
        for seed in seeds:
            run = dataclasses.replace(base, seed=seed, sets=sets)
            record = None
            if record_failures is not None:
                prefix = f"setting_{number}_" if len(settings) > 1 else ""
                record = str(record_failures.resolve() / f"{prefix}seed_{seed}.rrd")
            jobs.append(TrialJob(run, name, len(jobs), record, also))
            report_of.append(reports[-1])
    if on_start is not None:
        on_start(reports)

    def handed_on(job: TrialJob, result: TrialResult) -> None:
        report_of[job.index].results.append(result)
        if on_result is not None:
            on_result(report_of[job.index], result)

    emit = Emit(jobs, handed_on)
    stopped = Counter()
    try:
        if in_process:
            for job in jobs:
                result = run_trial(job, plugins)
                if result.outcome == "aborted":  # Ctrl-C or SIGTERM: stop the batch
                    stopped.add()
                    raise KeyboardInterrupt(result.message)
                emit.add(job, result)
        elif engine.name == "ray":
            from trrg_bt.tools.trials.ray_engine import run_on_ray

            run_on_ray(jobs, engine.address, emit, stopped)
        else:
            from trrg_bt.tools.trials.local_pool import run_pool

            run_pool(jobs, min(engine.workers, runs), emit, stopped)
    except KeyboardInterrupt as interrupt:
        emit.flush()
        raise TrialsInterrupted(reports, runs, stopped.count) from interrupt
    return reports


def _prepare(
    plugins: Plugins,
    tree,
    scorers: Sequence[str],
    backend_name: str | None,
    scene: str | None,
    seed: int,
    rate_hz: float,
    calibrate: bool,
) -> str:
    """Check the scorers can judge this backend (a factory raises UsageError if not) and,
    for runs in other processes, build the tree's sensors once here: a self-calibrating
    backend calibrates now, in one process, and the workers find the files made."""
    backend = make_backend(plugins, backend_name, scene, seed, rate_hz)
    try:
        for scorer in scorers:
            plugins.scorers[scorer](tree, backend)
        if calibrate:
            for sensor in make_sensors(plugins, backend, tree):
                sensor.close()
    finally:
        backend.close()
    return backend.name
