"""A buggy outside behaviour ends the run: an exception, a return value that is not a
Status, a start/setup/terminate that raises, a sys.exit, or an update() that blocks its
tick. Each ends in the safe stop with exit 3 and one message naming the node path, its
type and its plugin; a hook that raises at load time ends the command with exit 2."""

from __future__ import annotations

import logging
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest
from outside_plugin import environment_with, install_plugin
from py_trees.common import Status

from trrg_bt.errors import TreeErrors
from trrg_bt.hooks.manager import DISABLE_ENV, load_plugins
from trrg_bt.hooks.registries import PluginError
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.runtime.launch import LaunchOptions, launch, load_tree, node_plugins
from trrg_bt.runtime.runner import EXIT_FAULT, EXIT_SUCCESS, RunConfig, run_tree
from trrg_bt.tree.node import Action, StatusError
from trrg_bt.tree.params import param

BIN = Path(sys.executable).parent
PLUGIN = "buggy_lab"


class Buggy(Action):
    """Turns roller B, then misbehaves as `fault` says on its third update (test node)."""

    type_name = "buggy"

    @dataclass(frozen=True)
    class Params:
        fault: str = param(
            "how to misbehave",
            "none",
            choices=(
                "none",
                "raise",
                "string",
                "none_returned",
                "start",
                "terminate",
                "exit",
            ),
        )

    def start(self) -> None:
        self.updates = 0
        self.ctx.hand.finger("B").command_roller_velocity(3.0)
        if self.params.fault == "start":
            raise RuntimeError("no roller B on this hand")

    def update(self):
        self.updates += 1
        if self.updates < 3:
            return Status.RUNNING
        fault = self.params.fault
        if fault == "raise":
            return 1 / 0
        if fault == "string":
            return "done"
        if fault == "none_returned":
            return None
        if fault == "exit":
            sys.exit(4)
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if self.params.fault == "terminate":
            raise ValueError("roller B would not stop")


class Blocker(Action):
    """Blocks its tick in update(), once, as `how` says (test node)."""

    type_name = "blocker"

    @dataclass(frozen=True)
    class Params:
        how: str = param(
            "sleep, busy or swallowing", "sleep", choices=("sleep", "busy", "swallowing")
        )
        block_s: float = param("wall time to block for", 0.3, range=(0.0, None))

    def start(self) -> None:
        self.ctx.hand.finger("A").command_roller_velocity(2.0)
        self.blocked = False

    def update(self) -> Status:
        if self.blocked:
            return Status.SUCCESS
        self.blocked = True
        until = time.perf_counter() + self.params.block_s
        if self.params.how == "sleep":
            time.sleep(self.params.block_s)
        elif self.params.how == "busy":
            while time.perf_counter() < until:
                pass
        else:
            try:  # a behaviour's own `except Exception` cannot keep the run from ending
                time.sleep(self.params.block_s)
            except Exception:
                pass
        return Status.RUNNING


class Setup(Action):
    """Raises in setup(), before the first tick (test node)."""

    type_name = "bad_setup"

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        raise OSError("calibration file unreadable")

    def update(self) -> Status:
        return Status.SUCCESS


def plugins_with(*node_types: type, name: str = PLUGIN):
    lab = SimpleNamespace(__name__=name)
    lab.trrg_register_nodes = hookimpl(lambda nodes: [nodes.add(t) for t in node_types])
    return load_plugins(extra=[lab])


def write_tree(tmp_path: Path, leaf: str) -> Path:
    tree = tmp_path / "t.yaml"
    tree.write_text(
        "version: 1\nmain: t\nscene: empty\ntrees:\n"
        f"  t: {{sequence: {{children: [{{wait: {{duration_s: 0.05}}}}, {leaf}]}}}}\n"
    )
    return tree


def tree_of(tmp_path: Path, plugins, body: str):
    path = tmp_path / "t.yaml"
    path.write_text(f"version: 1\nmain: t\ntrees:\n  t: {body}\n")
    return load_tree(path, plugins)


class Keep:
    """Keeps the run's backend, to look at the safe stop after the run."""

    def on_start(self, run):
        self.backend = run.backend

    def on_tick(self, run):
        pass

    def on_end(self, run, result):
        pass


def assert_safe_stop(backend) -> None:
    """The last hand command stops both rollers; the arm was told to stop."""
    last = backend.hand_commands()[-1]
    assert all(f.roller_velocity_rad_s == 0.0 for f in last.fingers.values()), last
    assert backend.arm_calls("stop"), "the arm was never told to stop"


def run_buggy(tmp_path: Path, fault: str, **options):
    keep = Keep()
    tree = write_tree(tmp_path, f"{{buggy: {{fault: {fault}}}}}")
    result = launch(
        LaunchOptions(tree=tree, backend="mock", timeout_s=2.0, **options),
        [keep],
        plugins_with(Buggy),
    )
    return result, keep.backend


ORIGIN = f"node type 'buggy', plugin '{PLUGIN}'"


@pytest.mark.parametrize(
    ("fault", "message", "ticks"),
    [
        ("raise", f"ZeroDivisionError in t/buggy: division by zero [update() of {ORIGIN}]", 7),
        ("string", f"t/buggy: update() returned 'done' (str), not a Status [{ORIGIN}]", 7),
        (
            "none_returned",
            f"t/buggy: update() returned None (NoneType), not a Status [{ORIGIN}]",
            7,
        ),
        ("start", f"RuntimeError in t/buggy: no roller B on this hand [start() of {ORIGIN}]", 5),
        (
            "terminate",
            f"ValueError in t/buggy: roller B would not stop [terminate() of {ORIGIN}]",
            7,
        ),
        ("exit", f"SystemExit in t/buggy: 4 [update() of {ORIGIN}]", 7),
    ],
    ids=["raise", "string", "none", "start", "terminate", "exit"],
)
def test_a_buggy_behaviour_ends_the_run_in_the_safe_stop_with_one_message(
    tmp_path, fault, message, ticks
):
    """The wait takes ticks 1-6 (t = 0 to 0.05 s); buggy starts on the 6th and misbehaves
    on its 3rd update, the 8th tick, which is not counted as done."""
    result, backend = run_buggy(tmp_path, fault)
    assert (result.outcome, result.exit_code) == ("error", EXIT_FAULT)
    assert result.message == message
    assert result.failing_path == "t/buggy"
    assert result.ticks == ticks  # the run ended on the first fault
    assert result.safe_stop_problems == []  # a terminate that raised is not asked again
    assert_safe_stop(backend)


def test_a_status_that_is_not_one_is_an_error_even_outside_a_run():
    node = Buggy("buggy", params={"fault": "string"})
    node.ctx = SimpleNamespace(
        hand=SimpleNamespace(
            finger=lambda f: SimpleNamespace(command_roller_velocity=lambda v: None)
        )
    )
    node.tick_once()
    node.tick_once()
    with pytest.raises(StatusError, match=r"update\(\) returned 'done' \(str\), not a Status"):
        node.tick_once()


def test_the_behaviour_before_the_fix_no_longer_runs_for_ever(tmp_path):
    """Without a timeout the run would have ticked on, logging the same error each tick."""
    tree = write_tree(tmp_path, "{buggy: {fault: string}}")
    result = launch(LaunchOptions(tree=tree, backend="mock"), plugins=plugins_with(Buggy))
    assert result.outcome == "error" and result.ticks == 7


def test_a_setup_that_raises_ends_the_run_before_the_first_tick(tmp_path, mock_backend):
    plugins = plugins_with(Setup)
    tree = tree_of(
        tmp_path,
        plugins,
        "{sequence: {children: [{roll: {finger: A, speed_rad_s: 1.0}}, bad_setup]}}",
    )
    backend = mock_backend("empty")
    result = run_tree(tree, backend, node_plugins=node_plugins(plugins))
    assert (result.outcome, result.exit_code, result.ticks) == ("error", EXIT_FAULT, 0)
    assert result.message == (
        "OSError in t/bad_setup: calibration file unreadable"
        f" [setup() of node type 'bad_setup', plugin '{PLUGIN}']"
    )
    assert_safe_stop(backend)


class RaisesOnStop(Action):
    """Runs for ever turning roller A; its terminate raises (test node)."""

    type_name = "raises_on_stop"

    def start(self) -> None:
        self.ctx.hand.finger("A").command_roller_velocity(1.0)

    def update(self) -> Status:
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            raise RuntimeError(f"{self.name} jammed")


def test_terminates_that_raise_when_the_run_is_stopped_are_each_named_and_the_rest_stop(
    tmp_path,
):
    """A timeout stops a parallel of three: two raise in terminate, the third still stops."""
    stopped = []

    class Quiet(RaisesOnStop):
        type_name = "quiet"

        def terminate(self, new_status: Status) -> None:
            stopped.append(new_status)

    tree = tmp_path / "t.yaml"
    tree.write_text(
        "version: 1\nmain: t\nscene: empty\ntrees:\n  t:\n    parallel:\n      children:\n"
        "        - raises_on_stop: {name: first}\n        - quiet\n"
        "        - raises_on_stop: {name: second}\n"
    )
    keep = Keep()
    result = launch(
        LaunchOptions(tree=tree, backend="mock", timeout_s=0.2),
        [keep],
        plugins_with(RaisesOnStop, Quiet),
    )
    assert (result.outcome, result.exit_code) == ("timeout", EXIT_FAULT)
    origin = f"node type 'raises_on_stop', plugin '{PLUGIN}'"
    assert result.safe_stop_problems == [
        f"stopping the tree: RuntimeError in t/first: first jammed [terminate() of {origin}]",
        f"stopping the tree: RuntimeError in t/second: second jammed [terminate() of {origin}]",
    ]
    assert stopped == [Status.INVALID]
    assert_safe_stop(keep.backend)


# --- plugin hooks that raise at load time ---------------------------------------------
class Unmakeable(Action):
    """A node type whose constructor has a bug (test node)."""

    type_name = "unmakeable"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        raise KeyError("roller_c")

    def update(self) -> Status:
        return Status.SUCCESS


def test_a_node_type_whose_constructor_raises_is_a_tree_error_at_its_node(tmp_path):
    """Not a traceback at build time: the node's position and path, the class, the error."""
    with pytest.raises(TreeErrors) as raised:
        write_tree(tmp_path, "{unmakeable: {}}")
        load_tree(tmp_path / "t.yaml", plugins_with(Unmakeable))
    text = str(raised.value)
    assert "t.yaml:5:" in text and "t/" in text, text
    assert "node type 'unmakeable'" in text and "Unmakeable" in text, text
    assert "KeyError: 'roller_c'" in text, text


def test_a_hook_that_raises_at_load_is_a_plugin_error_naming_plugin_hook_and_error():
    lab = SimpleNamespace(__name__="flaky_lab")

    def register(nodes):
        raise KeyError("ROLLER_MODEL")

    lab.trrg_register_nodes = hookimpl(register)
    with pytest.raises(PluginError) as caught:
        load_plugins(extra=[lab])
    assert str(caught.value) == (
        "plugin 'flaky_lab': trrg_register_nodes raised KeyError: 'ROLLER_MODEL'"
        f" (set {DISABLE_ENV}=flaky_lab to run without it)"
    )


# --- the command line: installed plugins ------------------------------------------------
PLUGIN_SOURCE = '''
import os
from py_trees.common import Status
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.tree.node import Action


class Sloppy(Action):
    """Returns a string where a Status belongs."""

    type_name = "sloppy"

    def update(self):
        return "done"


@hookimpl
def trrg_register_nodes(nodes):
    if os.environ.get("SLOPPY_LAB_LICENCE") == "unreachable":
        raise RuntimeError("licence server unreachable")
    nodes.add(Sloppy)
'''


@pytest.fixture
def sloppy_site(tmp_path) -> Path:
    """A site directory with the `sloppy` plugin installed (its dist-info and module)."""
    return install_plugin(tmp_path / "site", "sloppy", PLUGIN_SOURCE, entry_point="sloppy_lab")


def trrg_run(site: Path, *args: str, **environ: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [BIN / "trrg-run", *args],
        env=environment_with(site, **environ),
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_trrg_run_ends_a_sloppy_behaviour_at_once_with_exit_3_and_says_it_once(
    sloppy_site, tmp_path
):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nmain: t\ntrees:\n  t: sloppy\n")
    done = trrg_run(sloppy_site, str(tree), "--backend", "mock", "--quiet")
    said = done.stdout + done.stderr
    assert done.returncode == EXIT_FAULT, said
    assert said.count("not a Status") == 1, said
    assert (
        "t: update() returned 'done' (str), not a Status"
        " [node type 'sloppy', plugin 'sloppy_lab']" in done.stdout
    )
    assert "ERROR (exit code 3)" in done.stdout and "ticks: 0 " in done.stdout
    assert "safe stop: ok" in done.stdout and "Traceback" not in said


def test_trrg_run_exits_2_when_a_plugin_hook_raises_at_load(sloppy_site, tmp_path):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nmain: t\ntrees:\n  t: {wait: {duration_s: 0.1}}\n")
    done = trrg_run(sloppy_site, str(tree), "--backend", "mock", SLOPPY_LAB_LICENCE="unreachable")
    assert done.returncode == 2, done.stdout + done.stderr
    assert done.stderr.count("licence server unreachable") == 1
    assert (
        "error: plugin 'sloppy_lab': trrg_register_nodes raised RuntimeError: licence server"
        f" unreachable (set {DISABLE_ENV}=sloppy_lab to run without it)" in done.stderr
    )
    assert "Traceback" not in done.stderr and done.stdout == ""


# --- a behaviour that blocks its tick ----------------------------------------------------
def blocked_run(tmp_path, mock_backend, how: str, block_s: float, realtime: bool, budget_s=None):
    plugins = plugins_with(Blocker)
    tree = tree_of(tmp_path, plugins, f"{{blocker: {{how: {how}, block_s: {block_s}}}}}")
    backend = mock_backend("empty")
    if realtime:
        backend.realtime = True
        backend.tick_budget_s, backend.overruns_to_stop = 0.01, 3
    started = time.perf_counter()
    result = run_tree(
        tree,
        backend,
        config=RunConfig(rate_hz=50.0, timeout_s=5.0, tick_budget_s=budget_s),
        node_plugins=node_plugins(plugins),
    )
    return result, backend, time.perf_counter() - started


BLOCKER = f"t [update() of node type 'blocker', plugin '{PLUGIN}']"


def test_a_simulated_tick_blocked_past_its_budget_is_reported_by_node_path(
    tmp_path, mock_backend, caplog
):
    with caplog.at_level(logging.WARNING, logger="trrg_bt.runtime.pacing"):
        result, _, _ = blocked_run(
            tmp_path, mock_backend, "sleep", 0.3, realtime=False, budget_s=0.1
        )
    assert (result.outcome, result.exit_code) == ("success", EXIT_SUCCESS)  # only reported
    (warning,) = [r.getMessage() for r in caplog.records]
    assert warning.startswith(f"tick 1: {BLOCKER} still working 10")
    assert warning.endswith(" ms into the tick (tick budget 100 ms)")


@pytest.mark.parametrize("how", ["sleep", "busy", "swallowing"])
def test_a_real_time_tick_blocked_in_update_ends_the_run_in_the_safe_stop(
    tmp_path, mock_backend, how
):
    """Budget 10 ms, 3 overruns to stop, 20 ms ticks: blocked 60 ms is as bad as those three
    overrunning ticks, and the run ends there instead of after the 5 s block."""
    result, backend, wall_s = blocked_run(tmp_path, mock_backend, how, 5.0, realtime=True)
    assert (result.outcome, result.exit_code) == ("fault", EXIT_FAULT)
    assert result.failing_path == "t"
    assert result.message.startswith(f"{BLOCKER} blocked tick 1 for 6")
    assert result.message.endswith(
        " ms, as long as 3 overrunning ticks in a row: the control loop cannot keep its rate"
    )
    assert wall_s < 2.0
    assert_safe_stop(backend)


def test_overruns_that_end_a_real_time_run_name_the_node_that_took_the_time(tmp_path, mock_backend):
    class Dawdle(Action):
        type_name = "dawdle"

        def update(self) -> Status:
            time.sleep(0.03)
            return Status.RUNNING

    plugins = plugins_with(Dawdle, name="slow_lab")
    tree = tree_of(tmp_path, plugins, "dawdle")
    backend = mock_backend("empty")
    backend.realtime = True
    backend.tick_budget_s, backend.overruns_to_stop = 0.01, 3
    result = run_tree(
        tree,
        backend,
        config=RunConfig(rate_hz=50.0, max_ticks=20),
        node_plugins=node_plugins(plugins),
    )
    assert (result.outcome, result.ticks, result.overruns) == ("fault", 3, 3)
    assert "3 ticks in a row took longer than their 10 ms budget (the last 3" in result.message
    assert (
        " ms, while t [update() of node type 'dawdle', plugin 'slow_lab'] was running): the"
        " control loop cannot keep its rate" in result.message
    )


def test_runs_off_the_main_thread_are_not_watched_but_still_run(tmp_path, mock_backend):
    """Signals reach the main thread only: elsewhere a run is judged at its ticks' ends."""
    results = []
    thread = threading.Thread(
        target=lambda: results.append(
            blocked_run(tmp_path, mock_backend, "sleep", 0.05, realtime=False, budget_s=0.01)[0]
        )
    )
    thread.start()
    thread.join(10)
    assert [r.outcome for r in results] == ["success"]


class SlowSensor:
    """A sensor whose first poll takes 150 ms of wall time (test stand-in)."""

    key = "/slow"

    def __init__(self):
        self.polls = 0

    def poll(self, now_s):
        self.polls += 1
        if self.polls == 1:
            time.sleep(0.15)
        return None

    def close(self):
        pass


def test_a_real_time_tick_slow_outside_the_tree_is_left_to_the_drivers(tmp_path, mock_backend):
    """Device reads and sensors have their own time limits and faults: the watch names them
    but ends only a tick that a node holds."""
    plugins = load_plugins()
    tree = tree_of(tmp_path, plugins, "{roll: {finger: A, speed_rad_s: 1.0}}")
    backend = mock_backend("empty")
    backend.realtime = True  # (its clock stands still: the run is bounded by ticks)
    backend.tick_budget_s, backend.overruns_to_stop = 0.01, 3
    result = run_tree(tree, backend, [SlowSensor()], RunConfig(rate_hz=50.0, max_ticks=5))
    assert (result.outcome, result.ticks, result.overruns) == ("timeout", 5, 1)
    assert result.message == "stopped after 5 ticks"


def test_the_watch_leaves_signals_as_it_found_them(tmp_path, mock_backend):
    import signal

    before = signal.getsignal(signal.SIGALRM)
    result, _, _ = blocked_run(tmp_path, mock_backend, "sleep", 0.05, realtime=False, budget_s=0.01)
    assert result.outcome == "success"
    assert signal.getsignal(signal.SIGALRM) is before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
