"""Results handed on in batch order as soon as every one before them is in, whatever
order the engine finishes them in; and the count of runs stopped by an interruption."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from trrg_bt.tools.trials.results import TrialResult
from trrg_bt.tools.trials.runs import TrialJob


class Emit:
    """Collects results by their job's place in the batch and hands them on in order."""

    def __init__(
        self, jobs: Sequence[TrialJob], on_result: Callable[[TrialJob, TrialResult], None]
    ):
        self.jobs = list(jobs)
        self.on_result = on_result
        self.done: dict[int, TrialResult] = {}
        self.next = 0

    def add(self, job: TrialJob, result: TrialResult) -> None:
        self.done[job.index] = result
        while self.next < len(self.jobs) and self.next in self.done:
            self.on_result(self.jobs[self.next], self.done[self.next])
            self.next += 1

    def flush(self) -> None:
        """Hand on the results still held back behind a trial that will not come."""
        for index in range(self.next, len(self.jobs)):
            if index in self.done:
                self.on_result(self.jobs[index], self.done[index])
        self.next = len(self.jobs)

    def results(self) -> list[tuple[TrialJob, TrialResult]]:
        return [(job, self.done[job.index]) for job in self.jobs if job.index in self.done]


class Counter:
    """The runs stopped in the safe stop, counted where an interruption cannot lose it."""

    def __init__(self) -> None:
        self.count = 0

    def add(self) -> None:
        self.count += 1
