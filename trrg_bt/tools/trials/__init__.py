"""trrg-trials: run a tree over many randomised seeds and score every run.

Each run is judged by a scorer (a plugin's, named by the tree file's `scorer:` key or
`--scorer`) from the simulator's ground truth, never from the tree's own outcome: a tree
that returns SUCCESS but drops the card is a failure. The report gives the success rate
with its 95 % Wilson score interval and the time to success over the successes; a sweep
gives one per setting of the tree's blackboard values, best first.

The runs go to an engine: this process, worker processes on this machine
(`local_pool.py`) or Ray tasks on a cluster (`ray_engine.py`). The batch (`batch.py`)
checks the input and lets the sensors calibrate once before any run starts, so workers
never calibrate concurrently; a run that crashes its process costs only its own trial,
and Ctrl-C stops every run in the safe stop and keeps the ones that finished.
"""

from trrg_bt.tools.trials.batch import Engine, run_sweep, run_trials, run_trials_of
from trrg_bt.tools.trials.command import trials_main
from trrg_bt.tools.trials.results import (
    TABLE_HEADER,
    TrialResult,
    TrialsInterrupted,
    TrialsReport,
    TrialsSummary,
    format_result,
    format_summary,
    wilson_interval,
)
from trrg_bt.tools.trials.runs import DEFAULT_TIMEOUT_S, TrialJob, resolve_scorer, run_trial

__all__ = [
    "DEFAULT_TIMEOUT_S",
    "TABLE_HEADER",
    "Engine",
    "TrialJob",
    "TrialResult",
    "TrialsInterrupted",
    "TrialsReport",
    "TrialsSummary",
    "format_result",
    "format_summary",
    "resolve_scorer",
    "run_sweep",
    "run_trial",
    "run_trials",
    "run_trials_of",
    "trials_main",
    "wilson_interval",
]
