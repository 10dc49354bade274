"""The Ray engine: one Ray task per trial (one CPU each), on a Ray cluster or on a Ray
instance started on this machine for the batch.

A task runs the trial in a Ray worker process, which loads the plugins installed where
it runs: every machine of the cluster needs the same packages (trrg-bt and the plugins
the tree uses). The tree itself travels with the task, as the BehaviorTree.CPP XML of the
file and everything it imports (which reads back to the same tree), so the workers need
no copy of the tree files. A worker process that dies costs only its trial; Ctrl-C
cancels every task (a running one gets KeyboardInterrupt: its run ends in the safe stop).
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from trrg_bt.errors import UsageError
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import catalogue
from trrg_bt.tools.trials.ordering import Counter, Emit
from trrg_bt.tools.trials.results import CRASH, TrialResult
from trrg_bt.tools.trials.runs import TrialJob, trial_reply
from trrg_bt.tree.btcpp import to_xml
from trrg_bt.tree.loader import load


def _ray():
    try:
        import ray
    except ImportError:
        raise UsageError("--engine ray needs Ray: pip install 'trrg-bt[cluster]'") from None
    return ray


def run_on_ray(jobs: list[TrialJob], address: str | None, emit: Emit, stopped: Counter) -> None:
    """Run `jobs` as Ray tasks; results go to `emit` as the tasks finish."""
    ray = _ray()
    started_here = address is None and not ray.is_initialized()
    try:
        ray.init(
            address=address,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
            ignore_reinit_error=True,
        )
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise UsageError(
            f"--engine ray: cannot reach Ray at {address or 'this machine'}: {error}"
        ) from None
    try:
        tree_xml = _flattened(jobs[0].options.tree)
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_trial)
        pending: dict[Any, TrialJob] = {task.remote(job, tree_xml): job for job in jobs}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    job = pending.pop(ref)
                    kind, payload = _outcome(ray, ref, job)
                    if kind == "usage":
                        raise UsageError(payload)
                    emit.add(job, payload)
        finally:
            stopped.count += _cancel(ray, pending, emit)
    finally:
        if started_here:
            ray.shutdown()


def _flattened(tree: Path) -> str:
    """The tree file and its imports as one text: the XML the workers load."""
    nodes = catalogue(load_plugins())
    return to_xml(load(tree, nodes), nodes)


def _ray_trial(job: TrialJob, tree_xml: str) -> tuple[str, Any]:
    """A Ray task: the tree written where this worker can read it, then the trial."""
    with tempfile.TemporaryDirectory(prefix="trrg-trial-") as folder:
        path = Path(folder) / (Path(job.options.tree).stem + ".xml")
        path.write_text(tree_xml)
        kind, payload = trial_reply(replace(job, options=replace(job.options, tree=path)))
    return kind, payload


def _outcome(ray, ref, job: TrialJob) -> tuple[str, Any]:
    try:
        return ray.get(ref)
    except ray.exceptions.TaskCancelledError:
        raise KeyboardInterrupt("cancelled") from None
    except ray.exceptions.RayError as error:  # the worker died, or Ray lost the task
        problem = f"the Ray worker running it failed: {type(error).__name__}"
        return "result", TrialResult(
            job.options.seed, CRASH, False, None, f"trial broke: {problem}", error=problem
        )


def _cancel(ray, pending: dict[Any, TrialJob], emit: Emit) -> int:
    """Cancel the tasks not done; a run that finished meanwhile is kept. Returns the runs
    that were stopped."""
    for ref in pending:
        ray.cancel(ref)
    stopped = 0
    for ref, job in pending.items():
        try:
            kind, payload = ray.get(ref, timeout=30)
        except Exception:  # cancelled before or while it ran
            stopped += 1
            continue
        if kind == "result" and payload.outcome != "aborted":
            emit.add(job, payload)
        else:
            stopped += 1
    return stopped
