"""Decorators. Time-based ones use the run's clock, so simulated runs are repeatable."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.common import OneShotPolicy, Status

from trrg_bt.tree.blackboard import Ref
from trrg_bt.tree.context import RunContext
from trrg_bt.tree.control import ControlType
from trrg_bt.tree.node import resolved_params
from trrg_bt.tree.params import param

_STATUSES = frozenset(Status)


class _LeanTick(py_trees.decorators.Decorator):
    """py_trees' Decorator.tick/stop with the same semantics, minus the debug strings
    they format on every call (most of a decorator's cost per tick)."""

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        yield from self.decorated.tick()
        new_status = self.update()
        if new_status not in _STATUSES:
            new_status = Status.INVALID
        if new_status != Status.RUNNING:
            self.stop(new_status)
        self.status = new_status
        yield self

    def stop(self, new_status: Status) -> None:
        self.terminate(new_status)
        if new_status == Status.INVALID:
            self.decorated.stop(new_status)
        if self.decorated.status == Status.RUNNING:
            self.decorated.stop(Status.INVALID)
        self.status = new_status


def _lean(cls: type) -> type:
    """`cls` (a py_trees decorator using Decorator.tick) with the lean tick."""
    return type(cls.__name__, (_LeanTick, cls), {"__doc__": cls.__doc__, "__module__": __name__})


class _ClockDecorator(_LeanTick):
    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, duration_s: float):
        super().__init__(name=name, child=child)
        self.duration_s = duration_s
        self.clock = None
        self.started_s = 0.0

    def setup(self, **kwargs: Any) -> None:
        context = kwargs.get("context")
        if not isinstance(context, RunContext):
            raise TypeError(f"{self.name}: setup needs context=RunContext")
        self.clock = context.clock

    def initialise(self) -> None:
        self.started_s = self.clock.now_s()

    def elapsed_s(self) -> float:
        return self.clock.now_s() - self.started_s


class Timeout(_ClockDecorator):
    """FAILURE if the child is still running after `duration_s` of run time."""

    def update(self) -> Status:
        if self.decorated.status in (Status.SUCCESS, Status.FAILURE):
            self.feedback_message = self.decorated.feedback_message
            return self.decorated.status
        if self.elapsed_s() >= self.duration_s - 1e-9:
            self.feedback_message = f"timed out after {self.duration_s:g} s"
            return Status.FAILURE
        return Status.RUNNING


class Delay(_ClockDecorator):
    """Wait `duration_s`, then run the child and return its status."""

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        if self.elapsed_s() < self.duration_s - 1e-9:
            self.status = Status.RUNNING
            self.feedback_message = f"waiting {self.duration_s - self.elapsed_s():.3f} s"
            yield self
            return
        yield from super().tick()

    def update(self) -> Status:
        self.feedback_message = self.decorated.feedback_message
        return self.decorated.status


class StatusToBlackboard(_LeanTick):
    """Pass the child's status through and write its name to a blackboard key."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, key: str):
        super().__init__(name=name, child=child)
        self.key = key
        self.blackboard = None

    def setup(self, **kwargs: Any) -> None:
        self.blackboard = kwargs["context"].blackboard

    def update(self) -> Status:
        self.blackboard.set(self.key, self.decorated.status.name)
        return self.decorated.status


@dataclass(frozen=True)
class NoParams:
    pass


@dataclass(frozen=True)
class DurationParams:
    duration_s: float = param("run time allowed or waited", range=(0.0, None))


@dataclass(frozen=True)
class RetryParams:
    num_failures: int = param(
        "tries: the retry fails when the child has failed this many times", 3, range=(1, None)
    )


@dataclass(frozen=True)
class RepeatParams:
    num_success: int = param("successes needed; -1 repeats for ever", -1, range=(-1, None))

    def __post_init__(self) -> None:
        if self.num_success == 0:
            raise ValueError("num_success is -1 (for ever) or at least 1, not 0")


@dataclass(frozen=True)
class OneShotParams:
    policy: str = param(
        "latch the first success only, or the first result either way",
        "on_success",
        choices=("on_success", "on_completion"),
    )


@dataclass(frozen=True)
class WaitForStatusParams:
    status: str = param(
        "the child status to wait for", "SUCCESS", choices=("SUCCESS", "FAILURE", "RUNNING")
    )


@dataclass(frozen=True)
class StatusKeyParams:
    key: str = param("blackboard key to write the status to (a key of the tree, or /absolute)")


def _wrap(cls):
    return lambda name, params, children: cls(name=name, child=children[0])


def _simple(type_name: str, doc: str, cls) -> ControlType:
    return ControlType(type_name, "decorator", doc, NoParams, _wrap(cls))


class _ReadsParams(_LeanTick):
    """A decorator whose parameters may come from blackboard keys: read each time it starts
    (a repeat's count set by `--set` or written by an earlier node), checked as the loader
    checks a literal, and set on the py_trees decorator as its attribute of the same name."""

    refs: dict[str, Ref] = {}  # none bound: the py_trees decorator as built
    blackboard = None

    def bind(self, path: str, params_cls: type, literals: dict[str, Any], refs: dict[str, Ref]):
        self.bound_path, self.params_cls = path, params_cls
        self.literals, self.refs = literals, refs

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        context = kwargs.get("context")
        if self.refs and isinstance(context, RunContext):
            self.blackboard = context.blackboard

    def initialise(self) -> None:
        if self.refs:
            for name, value in dataclasses.asdict(self._read()).items():
                setattr(self, name, value)
        super().initialise()

    def _read(self) -> Any:
        return resolved_params(
            self.bound_path, self.params_cls, self.literals, self.refs, self.blackboard
        )


def _reads_params(cls: type) -> type:
    """`cls` (a py_trees decorator) with the lean tick and parameters from the blackboard."""
    return type(cls.__name__, (_ReadsParams, cls), {"__doc__": cls.__doc__, "__module__": __name__})


class _Lean:
    """The py_trees decorators that tick through Decorator.tick, with the lean tick."""

    Retry = _reads_params(py_trees.decorators.Retry)
    Repeat = _reads_params(py_trees.decorators.Repeat)
    Condition = _lean(py_trees.decorators.Condition)
    Inverter = _lean(py_trees.decorators.Inverter)
    FailureIsSuccess = _lean(py_trees.decorators.FailureIsSuccess)
    SuccessIsFailure = _lean(py_trees.decorators.SuccessIsFailure)
    FailureIsRunning = _lean(py_trees.decorators.FailureIsRunning)
    SuccessIsRunning = _lean(py_trees.decorators.SuccessIsRunning)
    RunningIsFailure = _lean(py_trees.decorators.RunningIsFailure)
    RunningIsSuccess = _lean(py_trees.decorators.RunningIsSuccess)
    PassThrough = _lean(py_trees.decorators.PassThrough)
    OneShot = py_trees.decorators.OneShot  # has its own tick


_pd = _Lean

TYPES = (
    ControlType(
        "timeout",
        "decorator",
        "fail the child if it runs longer than duration_s",
        DurationParams,
        lambda n, p, c: Timeout(n, c[0], p.duration_s),
    ),
    ControlType(
        "delay",
        "decorator",
        "wait duration_s before starting the child",
        DurationParams,
        lambda n, p, c: Delay(n, c[0], p.duration_s),
    ),
    ControlType(
        "retry",
        "decorator",
        "run the child again after a failure, up to num_failures",
        RetryParams,
        lambda n, p, c: _pd.Retry(n, c[0], num_failures=p.num_failures),
        bound_params=("num_failures",),
    ),
    ControlType(
        "repeat",
        "decorator",
        "run the child again after each success",
        RepeatParams,
        lambda n, p, c: _pd.Repeat(n, c[0], num_success=p.num_success),
        bound_params=("num_success",),
    ),
    ControlType(
        "one_shot",
        "decorator",
        "run the child to completion once, then keep that result",
        OneShotParams,
        lambda n, p, c: _pd.OneShot(
            n,
            c[0],
            policy=OneShotPolicy.ON_SUCCESSFUL_COMPLETION
            if p.policy == "on_success"
            else OneShotPolicy.ON_COMPLETION,
        ),
    ),
    ControlType(
        "wait_for_status",
        "decorator",
        "RUNNING until the child returns the given status",
        WaitForStatusParams,
        lambda n, p, c: _pd.Condition(n, c[0], status=Status[p.status]),
    ),
    ControlType(
        "status_to_blackboard",
        "decorator",
        "write the child's status to a blackboard key",
        StatusKeyParams,
        lambda n, p, c: StatusToBlackboard(n, c[0], p.key),
        key_params=("key",),
    ),
    _simple("inverter", "swap SUCCESS and FAILURE", _pd.Inverter),
    _simple("force_success", "turn FAILURE into SUCCESS", _pd.FailureIsSuccess),
    _simple("force_failure", "turn SUCCESS into FAILURE", _pd.SuccessIsFailure),
    _simple("failure_is_success", "turn FAILURE into SUCCESS", _pd.FailureIsSuccess),
    _simple("success_is_failure", "turn SUCCESS into FAILURE", _pd.SuccessIsFailure),
    _simple("failure_is_running", "turn FAILURE into RUNNING", _pd.FailureIsRunning),
    _simple("success_is_running", "turn SUCCESS into RUNNING", _pd.SuccessIsRunning),
    _simple("running_is_failure", "turn RUNNING into FAILURE", _pd.RunningIsFailure),
    _simple("running_is_success", "turn RUNNING into SUCCESS", _pd.RunningIsSuccess),
    _simple("pass_through", "return the child's status unchanged", _pd.PassThrough),
)
