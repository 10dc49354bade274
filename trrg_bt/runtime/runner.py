"""The tick loop: read devices, update sensors, tick the tree, write commands, step.

Every way a run can end (success, failure, timeout, exception, Ctrl-C, SIGTERM, driver
fault, a behaviour that raises, returns something that is not a Status or blocks its
tick) goes through the same safe stop before the run returns, with one message naming
the node, its type and the plugin that brought it.
"""

from __future__ import annotations

import math
import signal
import threading
import time
import traceback
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, Protocol

import py_trees
from py_trees.common import Status

from trrg_bt.errors import DriverFault, StartupError
from trrg_bt.hal.backend import Backend
from trrg_bt.hal.sensor import Sensor
from trrg_bt.runtime.pacing import BlockedTick, Culprit, Pacer, outside_the_tree
from trrg_bt.runtime.safe_stop import safe_stop
from trrg_bt.tree.blackboard import (
    ARM_STATE_KEY,
    HAND_COMMAND_KEY,
    HAND_STATE_KEY,
    Blackboard,
)
from trrg_bt.tree.builder import BuiltTree, TreeNode
from trrg_bt.tree.context import DeviceHandles, RunContext, device_handles
from trrg_bt.tree.node import StatusError

EXIT_SUCCESS = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_FAULT = 3


class Aborted(Exception):
    """The run was asked to stop (SIGTERM)."""


# A simulated tick has no wall-clock deadline, but one still working after this long is
# a behaviour blocked in its update(), not a slow machine: it is reported, by node path.
SIMULATED_TICK_BUDGET_S = 2.0


@dataclass(frozen=True)
class RunConfig:
    rate_hz: float = 100.0
    timeout_s: float | None = None
    max_ticks: int | None = None
    # Wall time one tick's work may take before what is running is reported (None: the
    # backend's budget when it runs in real time, else SIMULATED_TICK_BUDGET_S).
    tick_budget_s: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be a positive number, got {self.rate_hz}")
        for name in ("timeout_s", "tick_budget_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")


@dataclass
class RunResult:
    outcome: str  # success | failure | timeout | aborted | fault | error
    exit_code: int
    message: str = ""
    failing_path: str | None = None
    ticks: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    overruns: int = 0
    safe_stop_problems: list[str] = field(default_factory=list)


class RunObserver(Protocol):
    """Something that watches a run: the terminal view, the recorder, a test."""

    def on_start(self, run: Run) -> None: ...

    def on_tick(self, run: Run) -> None: ...

    def on_end(self, run: Run, result: RunResult) -> None: ...


@dataclass
class Run:
    """The live state of one run, as observers see it."""

    tree: BuiltTree
    backend: Backend
    context: RunContext  # what the behaviours hold
    handles: DeviceHandles  # the same hand, arm and clock, as the runner fills them
    config: RunConfig
    tick: int = 0
    wall_start_s: float = 0.0

    @property
    def now_s(self) -> float:
        return self.backend.devices.clock.now_s()

    def statuses(self) -> dict[str, Status]:
        return {node.path: node.behaviour.status for node in self.tree.nodes}


def run_tree(
    tree: BuiltTree,
    backend: Backend,
    sensors: Sequence[Sensor] = (),
    config: RunConfig = RunConfig(),
    observers: Iterable[RunObserver] = (),
    controllers: dict[str, Any] | None = None,
    blackboard: Blackboard | None = None,
    node_plugins: Mapping[str, str] | None = None,
) -> RunResult:
    """Tick `tree` on `backend` until it finishes, times out or is stopped.

    Pass `blackboard` to look at it after the run (tests do); by default each run
    has its own. `node_plugins` (node type -> the plugin that registered it) lets a
    behaviour's fault name its plugin.
    """
    observers = list(observers)
    blackboard = blackboard if blackboard is not None else Blackboard()
    for key, value in tree.initial_blackboard.items():
        blackboard.set(key, value)
    handles = device_handles(backend.devices)
    context = RunContext(
        handles.hand,
        handles.arm,
        handles.clock,
        blackboard,
        config.rate_hz,
        dict(controllers or {}),
    )
    run = Run(tree, backend, context, handles, config, wall_start_s=time.perf_counter())
    faults = _NodeFaults(tree, node_plugins or {})
    period_s = 1.0 / config.rate_hz
    pacer = Pacer(
        period_s,
        _tick_budget_s(config, backend),
        backend.overruns_to_stop,
        backend.realtime,
        faults.running_at,
    )
    result: RunResult | None = None
    restore_signals = _raise_on_sigterm()
    nothing_moved = False  # a failed start-up check: no safe stop to make
    try:
        with pacer:
            backend.start()
            for node in tree.nodes:
                node.behaviour.setup(context=context)
            for observer in observers:
                observer.on_start(run)
            while True:
                pacer.start_tick()
                _publish_inputs(run, sensors)
                for _ in tree.root.tick():
                    pass
                handles.send(backend.devices)
                blackboard.set(HAND_COMMAND_KEY, handles.hand.pending)
                run.tick += 1
                for observer in observers:
                    observer.on_tick(run)
                result = _finished(run)
                if result is not None:
                    break
                backend.check_faults()
                pacer.end_tick()
                if not backend.realtime:
                    backend.step(period_s)
    except StartupError as error:
        nothing_moved = True
        result = RunResult("fault", EXIT_FAULT, f"start-up check failed: {error}")
    except DriverFault as fault:
        result = RunResult("fault", EXIT_FAULT, f"driver fault: {fault}")
    except BlockedTick as blocked:
        result = RunResult("fault", EXIT_FAULT, str(blocked), failing_path=blocked.path)
    except KeyboardInterrupt:
        result = RunResult("aborted", EXIT_FAULT, "interrupted (Ctrl-C)")
    except Aborted as stop:
        result = RunResult("aborted", EXIT_FAULT, str(stop))
    except (Exception, SystemExit) as error:  # a plugin's sys.exit() must not skip the stop
        path, message = faults.message(error)
        faults.retire_terminate(error)
        result = RunResult("error", EXIT_FAULT, message, failing_path=path)
    finally:
        ended_s = run.now_s  # before the safe stop and the closing, which real time goes on through
        problems = _shut_down(run, sensors, faults, safe_stop_first=not nothing_moved)
        restore_signals()
    assert result is not None
    result.ticks = run.tick
    result.sim_time_s = ended_s
    result.wall_time_s = time.perf_counter() - run.wall_start_s
    result.overruns = pacer.overruns
    result.safe_stop_problems = problems
    for observer in observers:
        observer.on_end(run, result)
    return result


def _tick_budget_s(config: RunConfig, backend: Backend) -> float:
    """The wall time a tick's work may take: the run's choice, else the backend's when it
    runs in real time (its period when it names none), else SIMULATED_TICK_BUDGET_S."""
    if config.tick_budget_s is not None:
        return config.tick_budget_s
    if backend.realtime:
        return backend.tick_budget_s or 1.0 / config.rate_hz
    return SIMULATED_TICK_BUDGET_S


def _publish_inputs(run: Run, sensors: Sequence[Sensor]) -> None:
    """One read of every device and sensor, into the handles and onto the blackboard."""
    devices, blackboard = run.backend.devices, run.context.blackboard
    hand_state = devices.hand.read()
    arm_state = devices.arm.read()
    run.handles.load(devices, arm_state)
    blackboard.set(HAND_STATE_KEY, hand_state)
    blackboard.set(ARM_STATE_KEY, arm_state)
    now_s = run.now_s
    for sensor in sensors:
        value = sensor.poll(now_s)
        if value is not None:
            blackboard.set(sensor.key, value)


def _finished(run: Run) -> RunResult | None:
    status = run.tree.root.status
    if status == Status.SUCCESS:
        return RunResult("success", EXIT_SUCCESS, "tree succeeded")
    if status == Status.FAILURE:
        path, message = failing_node(run.tree)
        return RunResult("failure", EXIT_FAILURE, message, failing_path=path)
    timeout_s = run.config.timeout_s
    if timeout_s is not None and run.now_s >= timeout_s - 1e-9:
        return RunResult("timeout", EXIT_FAULT, f"run timed out after {timeout_s:g} s")
    if run.config.max_ticks is not None and run.tick >= run.config.max_ticks:
        return RunResult("timeout", EXIT_FAULT, f"stopped after {run.tick} ticks")
    return None


def failing_node(tree: BuiltTree) -> tuple[str, str]:
    """The deepest failed node along the failure's chain, with its message."""
    node: py_trees.behaviour.Behaviour = tree.root
    while True:
        failed = [c for c in node.children if c.status == Status.FAILURE]
        if not failed:
            break
        node = failed[-1]
    message = node.feedback_message or "failed"
    return tree.path_of(node), message


class _NodeFaults:
    """Says which node a fault happened in, by the frames that were running: the innermost
    frame of a method of one of the tree's behaviours names the node and the method."""

    def __init__(self, tree: BuiltTree, node_plugins: Mapping[str, str]):
        self.nodes = {id(n.behaviour): n for n in tree.nodes}
        self.node_plugins = node_plugins

    def innermost(self, frames: Iterable[FrameType]) -> tuple[TreeNode, str] | None:
        """The node and method of the innermost of `frames` (outermost first) that is a
        method of one of the tree's behaviours."""
        found = None
        for frame in frames:
            node = self.nodes.get(id(frame.f_locals.get("self")))
            if node is not None:
                found = (node, frame.f_code.co_name)
        return found

    def origin(self, node: TreeNode) -> str:
        """The node's type and where it comes from: its plugin, else its class's module."""
        plugin = self.node_plugins.get(node.type_name)
        if plugin is not None:
            return f"node type '{node.type_name}', plugin '{plugin}'"
        cls = type(node.behaviour)
        return f"node type '{node.type_name}', class {cls.__module__}.{cls.__qualname__}"

    def message(self, error: BaseException) -> tuple[str | None, str]:
        """The failing node's path (None: outside the tree) and the run's one message."""
        found = self.innermost(frame for frame, _ in traceback.walk_tb(error.__traceback__))
        if found is None:
            return None, f"{type(error).__name__}: {error}"
        node, method = found
        if isinstance(error, StatusError):
            return node.path, f"{node.path}: {error} [{self.origin(node)}]"
        return (
            node.path,
            f"{type(error).__name__} in {node.path}: {error} [{method}() of {self.origin(node)}]",
        )

    def retire_terminate(self, error: BaseException) -> bool:
        """If `error` came out of a node's `terminate`, never call that one again (the
        stop at the end of the run would only raise it a second time). True if so."""
        found = self.innermost(frame for frame, _ in traceback.walk_tb(error.__traceback__))
        if found is None or found[1] != "terminate":
            return False
        found[0].behaviour.terminate = _terminated_already
        return True

    def running_at(self, frame: FrameType | None) -> Culprit:
        """What was running in `frame` (the interrupted one): a node and its method, or
        the runner's own work."""
        found = self.innermost(reversed(list(_outwards(frame))))
        if found is None:
            return outside_the_tree(frame)
        node, method = found
        return node.path, f"{node.path} [{method}() of {self.origin(node)}]"


def _outwards(frame: FrameType | None) -> Iterator[FrameType]:
    while frame is not None:
        yield frame
        frame = frame.f_back


def _shut_down(
    run: Run, sensors: Sequence[Sensor], faults: _NodeFaults, safe_stop_first: bool = True
) -> list[str]:
    """Stop the tree, then the one safe stop, then close everything; never raises."""
    with _signals_ignored():
        problems = _stop_tree(run.tree, faults)
        if safe_stop_first:
            problems += safe_stop(run.backend.devices)
        for sensor in sensors:
            try:
                sensor.close()
            except Exception as error:
                problems.append(f"closing sensor {sensor.key}: {error}")
        try:
            run.backend.close()
        except Exception as error:
            problems.append(f"closing backend: {error}")
        return problems


def _stop_tree(tree: BuiltTree, faults: _NodeFaults) -> list[str]:
    """Stop the running nodes (their `terminate`). A node whose `terminate` raises is named
    and not asked again, and the stop goes on to the nodes its raise skipped."""
    problems: list[str] = []
    for _ in range(len(tree.nodes) + 1):  # each raise takes one node out
        try:
            if tree.root.status == Status.RUNNING:
                tree.root.stop(Status.INVALID)
            break
        except Exception as error:
            problems.append(f"stopping the tree: {faults.message(error)[1]}")
            if not faults.retire_terminate(error):
                break
    return problems


def _terminated_already(new_status: Status) -> None:
    """Stands in for the `terminate` of a node whose own raised during the stop."""


def _raise_on_sigterm():
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise Aborted("terminated (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, previous)


class _signals_ignored:
    """Hold off Ctrl-C and SIGTERM while the safe stop runs."""

    def __enter__(self):
        self._saved = None
        if threading.current_thread() is threading.main_thread():
            self._saved = (
                signal.signal(signal.SIGINT, signal.SIG_IGN),
                signal.signal(signal.SIGTERM, signal.SIG_IGN),
            )

    def __exit__(self, *exc):
        if self._saved is not None:
            signal.signal(signal.SIGINT, self._saved[0])
            signal.signal(signal.SIGTERM, self._saved[1])
        return False
