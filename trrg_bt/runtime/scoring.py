"""Judging a run from the world's ground truth, not from the tree's own opinion.

A scorer is a run observer: it watches the run (`on_start`, `on_tick`, `on_end`) through
the backend's ground truth, which behaviours never see, and then gives a `Verdict`. A
tree that returns SUCCESS but drops the card is a failure. Scorers are added by plugins
through the `trrg_register_scorers` hook; `trrg-trials` attaches one to every run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from py_trees.common import Status

from trrg_bt.errors import UsageError

if TYPE_CHECKING:
    from trrg_bt.hal.backend import Backend
    from trrg_bt.runtime.runner import Run, RunResult
    from trrg_bt.tree.builder import BuiltTree


@dataclass(frozen=True)
class Verdict:
    """A scorer's judgement of one run."""

    success: bool
    time_to_success_s: float | None  # run time from which the task stayed done to the end
    detail: str  # a short reason, e.g. "card_1 held" or "2 cards off the deck"
    data: dict[str, Any] | None = None  # what the scorer recorded, for an experiment's tables


class Scorer:
    """A run observer that judges the run; `verdict()` is read after the run."""

    def on_start(self, run: Run) -> None:
        pass

    def on_tick(self, run: Run) -> None:
        pass

    def on_end(self, run: Run, result: RunResult) -> None:
        pass

    def verdict(self) -> Verdict:
        raise NotImplementedError


# factory(tree, backend) -> Scorer; raises UsageError for a backend it cannot judge
ScorerFactory = Callable[["BuiltTree", "Backend"], Scorer]


class SampledScorer(Scorer):
    """A scorer that looks at the world every `every_ticks` ticks (ground truth is not
    free), at the start, and on the run's last tick.

    Subclasses implement `sample(run)`. The last tick is recognised in `on_tick` when the
    tree has finished or the run's tick or time limit is reached; for runs that end
    otherwise (a fault, an exception) `on_end` takes one more sample if the world can
    still be read.
    """

    def __init__(self, every_ticks: int = 5):
        if every_ticks < 1:
            raise ValueError(f"every_ticks must be 1 or more, got {every_ticks}")
        self.every_ticks = every_ticks
        self.result: RunResult | None = None
        self._sampled_tick: int | None = None

    def sample(self, run: Run) -> None:
        raise NotImplementedError

    def on_start(self, run: Run) -> None:
        self._take(run)

    def on_tick(self, run: Run) -> None:
        if run.tick % self.every_ticks == 0 or _last_tick(run):
            self._take(run)

    def on_end(self, run: Run, result: RunResult) -> None:
        self.result = result
        if self._sampled_tick != run.tick:
            try:
                self._take(run)
            except Exception:  # the world is gone (closed): judge from the last sample
                pass

    def _take(self, run: Run) -> None:
        self.sample(run)
        self._sampled_tick = run.tick


def _last_tick(run: Run) -> bool:
    """Whether the runner stops after this tick (its `_finished` conditions)."""
    if run.tree.root.status in (Status.SUCCESS, Status.FAILURE):
        return True
    config = run.config
    if config.max_ticks is not None and run.tick >= config.max_ticks:
        return True
    return config.timeout_s is not None and run.now_s >= config.timeout_s - 1e-9


def ground_truth_of(backend: Backend, scorer: str) -> Callable[[], Any]:
    """The backend's `ground_truth` method; a `UsageError` saying so if it has none."""
    read = getattr(backend, "ground_truth", None)
    if not callable(read):
        raise UsageError(
            f"scorer '{scorer}' judges runs from the world's ground truth, and backend"
            f" '{backend.name}' has none (trials can be scored on a simulated backend only)"
        )
    return read
