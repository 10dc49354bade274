"""The hardware backend end to end against the emulated rig: the real drivers (dynamixel_sdk,
the motor-board protocol over serial, ur_rtde, the MJPEG reader) run a tree; a failed
start-up check ends the run before anything moves; each fault while running (issue 15's
list) ends in the safe stop with one message naming the device and what happened, within a
bounded time of the fault; nothing is left behind (threads, child processes, open files,
listening ports).

How soon the safe stop came is measured on the emulators: a watcher thread injects the fault
while both rollers turn, then notes when each board's roller motor stands still and whether
a command stopped it (the safe stop) or its board's own watchdog. Run with `-s` to see the
times.
"""

from __future__ import annotations

import gc
import itertools
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from leftovers import children_of, listening_ports
from py_trees.common import Status

from trrg_bt.drivers.hardware.emulators.rig import SERVO_IDS, EmulatedRig
from trrg_bt.drivers.hardware.emulators.servo_bus import OVERLOAD_ERROR
from trrg_bt.drivers.hardware.emulators.ur_controller import PORTS as UR_PORTS
from trrg_bt.drivers.hardware.motor_board_protocol import BoardFlag
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.plugins.base import TimedAction
from trrg_bt.runtime.launch import LaunchOptions, launch
from trrg_bt.tree.params import param

TREES = Path(__file__).parents[1] / "trees"
T01 = TREES / "tutorial" / "t01_sequence.yaml"  # roll A, wait, roll both: no touch needed
ROOT = Path(__file__).parents[1]
ROLLER = 1  # the roller is motor 1 of a finger's board
TRRG_RUN = Path(sys.executable).parent / "trrg-run"
# The emulators share this process, and two cores with whatever else runs: two 30 fps
# camera encoders take half a core, and on a busy machine this process can be off the CPU
# for tens of ms, so that a reply (or a write: pyserial's write timeout) looks late, or the
# boards' watchdogs see no command. That is no fault under test, so here the cameras run at
# 10 fps, replies and writes may take 50 ms (the hardware file's default: 20), the boards'
# watchdogs wait 300 ms (100) and overruns are counted but do not stop a run (5 in a row
# do), except where they are the test.
CAMERA_RATE_HZ = 10.0
LOADED_MACHINE = {
    "servo_bus": {"timeout_s": 0.05},
    "motor_boards": {"timeout_s": 0.05, "watchdog_s": 0.3},
    "pacing": {"overruns_to_stop": 1000},
}

# Both rollers turn until the run is stopped; `dawdle` is the test node below.
KEEP_ROLLING = """\
version: 1
main: keep_rolling
trees:
  keep_rolling:
    parallel:
      children:
        - roll: {finger: both, speed_rad_s: 2.0, opposite: true}
"""


class Dawdle(TimedAction):
    """After `after_s` of run time, take `sleep_s` of wall time in each of the next `ticks`
    ticks: a slow node, or the host stalling (test node). Notes when the first slow tick
    began in `Dawdle.began_at` (time.perf_counter)."""

    type_name = "dawdle"
    began_at: float | None = None

    @dataclass(frozen=True)
    class Params:
        after_s: float = param("run time before the first slow tick", 0.5, range=(0.0, None))
        sleep_s: float = param("wall time each slow tick takes", 0.02, range=(0.0, 1.0))
        ticks: int = param("how many slow ticks", 1_000_000, range=(1, None))

    def initialise(self) -> None:
        super().initialise()
        self.slow_ticks = 0

    def update(self) -> Status:
        if self.elapsed_s() >= self.params.after_s and self.slow_ticks < self.params.ticks:
            if Dawdle.began_at is None:
                Dawdle.began_at = time.perf_counter()
            self.slow_ticks += 1
            time.sleep(self.params.sleep_s)
        return Status.RUNNING


@pytest.fixture(scope="module")
def plugins():
    """The installed plugins and the `dawdle` node."""
    lab = SimpleNamespace(__name__="test_hardware_backend_nodes")
    lab.trrg_register_nodes = hookimpl(lambda nodes: nodes.add(Dawdle))
    return load_plugins(extra=[lab])


# --- what a test leaves behind ---------------------------------------------------------

_hosts = (f"127.0.0.{i}" for i in itertools.count(60))


def _fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


def _free_host() -> str:
    """A loopback address with none of the UR controller's ports taken, from .60 up."""
    for _ in range(150):
        host = next(_hosts)
        if not listening_ports(host) & set(UR_PORTS):
            return host
    raise RuntimeError("no free 127.0.0.x address")


@pytest.fixture
def rig(tmp_path):
    """An emulated rig on its own loopback address, and its hardware file; afterwards no
    thread, child process, open file or listening port of it is left."""
    host = _free_host()
    threads, children, fds = set(threading.enumerate()), children_of(), _fds()
    rig = EmulatedRig(host, calibration_dir=tmp_path)
    for camera in rig.cameras.values():
        camera.rate_hz = CAMERA_RATE_HZ
    with rig:
        rig.hardware_file = tmp_path / "hardware.yaml"
        rig.hardware_file.write_text(rig.hardware_yaml())
        edit_hardware_file(rig, **LOADED_MACHINE)
        camera_ports = {camera.port for camera in rig.cameras.values()}
        yield rig
    gc.collect()  # a fault's traceback may still hold a driver's socket or ur_rtde interface
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and (
        set(threading.enumerate()) - threads or children_of() - children or _fds() - fds
    ):
        time.sleep(0.05)
    assert not set(threading.enumerate()) - threads, "threads left behind"
    assert rig.arm.process is None, "the UR controller emulator was not closed"
    assert not children_of() - children, "a child process (an emulator?) is left"
    assert not _fds() - fds, "a file descriptor (a port, a socket?) is still open"
    assert not listening_ports(host), f"a port still listens on {host}"
    assert not listening_ports("127.0.0.1") & camera_ports, "a camera port still listens"


def edit_hardware_file(rig, **sections: dict) -> None:
    """Set keys in sections of the rig's hardware file."""
    settings = yaml.safe_load(rig.hardware_file.read_text())
    for name, values in sections.items():
        settings.setdefault(name, {}).update(values)
    rig.hardware_file.write_text(yaml.safe_dump(settings, sort_keys=False))


def run(rig, tree=T01, plugins=None, **options):
    return launch(
        LaunchOptions(tree=tree, backend="hardware", hardware_file=rig.hardware_file, **options),
        plugins=plugins,
    )


# --- the faults --------------------------------------------------------------------------


@dataclass
class Watch:
    """Injects a fault once both rollers turn, then notes when each roller stands still.

    The wait for the rollers (a run starting on a loaded machine: imports, the start-up
    checks) has its own allowance, so that only the time after the fault is held to
    `timeout_s`."""

    rig: EmulatedRig
    inject: Callable[[EmulatedRig], float | None]  # returns when it struck, if not now
    settle_s: float = 0.3
    timeout_s: float = 10.0  # from the fault to both rollers standing still
    startup_s: float = 60.0  # for the run to start and both rollers to turn
    injected_at: float | None = None
    stopped_at: dict[str, float] = field(default_factory=dict)
    by_watchdog: dict[str, bool] = field(default_factory=dict)  # else by a command
    error: BaseException | None = None
    injected: threading.Event = field(default_factory=threading.Event)  # or gave up

    def start(self) -> Watch:
        self._thread = threading.Thread(target=self._run, name="fault-watch", daemon=True)
        self._thread.start()
        return self

    def join(self, run_said: str) -> None:
        self._thread.join(self.startup_s + self.timeout_s)
        assert not self._thread.is_alive(), "the fault watch did not end"
        assert self.error is None, f"{self.error!r}; the run said: {run_said}"

    def reaction_s(self, fingers=FINGERS) -> float:
        """From the fault to the rollers of `fingers` standing still."""
        assert self.injected_at is not None and len(self.stopped_at) == 2, (self, "no stop")
        return max(self.stopped_at[f] for f in fingers) - self.injected_at

    def _stopped_at(self, finger: str, by_watchdog: bool) -> float:
        """When the roller seen still now stopped: when its board took the command to stop,
        if one came after the fault (this thread may see it only once the run's thread
        lets go of the GIL, which ur_rtde's destructors hold for 0.5 s each while the
        backend closes), else now."""
        seen_at = time.perf_counter()
        commanded_at = self.rig.boards[finger].board.motors[ROLLER].stop_commanded_at_s
        if by_watchdog or commanded_at is None:
            return seen_at
        stopped_at = seen_at - (time.monotonic() - commanded_at)
        assert self.injected_at is not None
        return stopped_at if stopped_at >= self.injected_at else seen_at

    def _roller(self, finger: str):
        state = self.rig.boards[finger].state()
        return state.motors[ROLLER], state.flags

    def _run(self) -> None:
        try:
            deadline = time.monotonic() + self.startup_s
            while not all(self._roller(f)[0].velocity_rad_s for f in FINGERS):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"the rollers never turned within {self.startup_s:g} s")
                time.sleep(0.002)
            time.sleep(self.settle_s)
            now = time.perf_counter()
            struck = self.inject(self.rig)
            self.injected_at = now if struck is None else struck
            self.injected.set()
            deadline = time.monotonic() + self.timeout_s
            while len(self.stopped_at) < len(FINGERS) and time.monotonic() < deadline:
                for finger in FINGERS:
                    roller, flags = self._roller(finger)
                    if finger not in self.stopped_at and roller.velocity_rad_s == 0.0:
                        by_watchdog = bool(flags & BoardFlag.WATCHDOG_TRIPPED)
                        self.stopped_at[finger] = self._stopped_at(finger, by_watchdog)
                        self.by_watchdog[finger] = by_watchdog
                time.sleep(0.0005)
        except BaseException as error:  # raised in the test by join()
            self.error = error
        finally:
            self.injected.set()


def _dawdling(rig) -> float:
    """The tree's dawdle node is the fault: wait until it begins, return when it did (it
    begins half a second of run time after the rollers turn, which on a loaded machine
    can take several seconds of wall time)."""
    deadline = time.monotonic() + 30.0
    while Dawdle.began_at is None:
        if time.monotonic() > deadline:
            raise TimeoutError("the dawdle node never dawdled")
        time.sleep(0.001)
    return Dawdle.began_at


@dataclass(frozen=True)
class Fault:
    name: str
    inject: Callable[[EmulatedRig], float | None]
    says: tuple[str, ...]  # what the run's message says, besides "driver fault: "
    within_s: float  # bound on fault to rollers stopped (the ideal: one 10 ms tick), for
    # those the safe stop stops (a watchdog's stop is seen late if it falls in the backend's
    # closing: ur_rtde's destructors hold the GIL for 0.5 s each), or if none, for both
    torque_off: tuple[int, ...] = ()  # servo IDs the fault itself switched off
    unreachable: str | None = None  # the device the safe stop cannot reach, if any
    watchdog_stops: tuple[str, ...] = ()  # fingers whose board's watchdog stops its roller
    dawdle: str | None = None  # a dawdle node's parameters, run beside the rollers
    hardware: dict[str, dict] = field(default_factory=dict)  # hardware-file settings


def servo(finger: str) -> str:
    return f"finger {finger}'s base servo (ID {SERVO_IDS[finger]})"


def board(finger: str) -> str:
    return f"finger {finger} motor board"


FAULTS = [
    Fault(
        "servo overload",
        lambda rig: rig.servo_bus.inject_hardware_error(SERVO_IDS["A"], OVERLOAD_ERROR),
        (servo("A"), "reports a hardware error: overload", "switched its torque off"),
        0.1,
        torque_off=(SERVO_IDS["A"],),
    ),
    Fault(
        "servo overheating",
        lambda rig: rig.servo_bus.set_temperature(SERVO_IDS["B"], 85),  # its limit: 80 C
        (servo("B"), "reports a hardware error: overheating", "reboot the servo"),
        0.1,
        torque_off=(SERVO_IDS["B"],),
    ),
    Fault(
        "servo corrupted reply",
        lambda rig: rig.servo_bus.corrupt_replies(SERVO_IDS["B"], 1),
        (servo("B"), "corrupted status packet"),
        0.1,
    ),
    Fault(
        "servo lost reply",
        lambda rig: rig.servo_bus.drop_replies(SERVO_IDS["A"], 1),
        (servo("A"), "did not answer the tick's sync read within 50 ms"),
        0.2,  # the reply timeout and a tick
    ),
    Fault(
        "servo bus timeout",
        lambda rig: rig.servo_bus.silence_bus(),
        (servo("A"), "did not answer the tick's sync read within 50 ms", "bus's power"),
        0.2,  # the tick's read and the safe stop's each wait out the timeout
        unreachable="base servo",
    ),
    Fault(
        "servo adapter unplugged",
        lambda rig: rig.servo_bus.unplug(),
        ("the servo bus", "is gone", "unplugged"),
        0.1,
        unreachable="servo bus",
    ),
    Fault(
        "motor board corrupted reply",
        lambda rig: rig.boards["A"].corrupt_replies(1),
        (board("A"), "failed its CRC check"),
        0.1,
    ),
    Fault(
        "motor board stops answering",
        lambda rig: rig.boards["B"].stop_answering(),
        (board("B"), "no reply to request", "within 50 ms", "hung, unpowered"),
        0.2,  # the reply timeout and a tick
        unreachable=board("B"),
    ),
    Fault(
        "motor board unplugged",
        lambda rig: rig.boards["A"].unplug(),
        (board("A"), "the port vanished", "unplugged"),
        0.1,  # B's; A's own watchdog stops its roller
        unreachable=board("A"),
        watchdog_stops=("A",),
    ),
    Fault(
        "motor board watchdog",  # the host stalls past the boards' 100 ms watchdog
        _dawdling,
        (board("A"), "watchdog tripped (no command for 100 ms)", "missed ticks"),
        0.2,  # the watchdog counts from the last command, a tick or so before the stall
        watchdog_stops=("A", "B"),
        # The stall outlasts the boards' watchdog, not the arm's (250 ms here); a shorter
        # watchdog would be tripped by a loaded machine before the stall.
        dawdle="{after_s: 0.4, sleep_s: 0.16, ticks: 1}",
        hardware={"motor_boards": {"watchdog_s": 0.1}, "arm": {"watchdog_hz": 4.0}},
    ),
    Fault(
        "UR protective stop",
        lambda rig: rig.arm.protective_stop("test collision"),
        ("UR5e at", "protective stop", "the arm has halted", "unlock the protective stop"),
        0.1,
    ),
    Fault(
        "RTDE disconnect",  # the controller vanishes (SIGKILL): its sockets reset
        lambda rig: rig.arm.kill(),
        ("UR5e at", "RTDE", "connection is lost"),  # whichever interface saw it first
        0.1,
        unreachable="UR5e",
    ),
    Fault(
        "camera stall",
        lambda rig: rig.cameras["B"].stall(),
        ("tactile camera B", "stalled: no frame for", "limit 0.2 s"),
        0.35,  # the stall limit (cameras.stall_s) itself is 200 ms
    ),
    Fault(
        "tick overruns",  # a node takes 40 ms of every 10 ms tick
        _dawdling,
        ("3 ticks in a row took longer than their 30 ms budget", "cannot keep its rate"),
        0.3,  # three 40 ms ticks
        dawdle="{after_s: 0.4, sleep_s: 0.04}",
        hardware={"pacing": {"tick_budget_s": 0.03, "overruns_to_stop": 3}},
    ),
]


@pytest.mark.parametrize("fault", FAULTS, ids=[f.name.replace(" ", "-") for f in FAULTS])
def test_a_fault_while_running_ends_in_the_safe_stop_with_a_clear_message(
    rig, tmp_path, plugins, fault
):
    tree = KEEP_ROLLING + (f"        - dawdle: {fault.dawdle}\n" if fault.dawdle else "")
    (tree_file := tmp_path / "keep_rolling.yaml").write_text(tree)
    edit_hardware_file(rig, **fault.hardware)
    Dawdle.began_at = None
    watch = Watch(rig, fault.inject).start()
    result = run(rig, tree_file, plugins, timeout_s=10.0)
    ended_at = time.perf_counter()
    watch.join(result.message)

    assert result.outcome == "fault" and result.exit_code == 3, result.message
    assert result.message.startswith("driver fault: ")
    for words in fault.says:
        assert words in result.message, result.message
    # The safe stop: both rollers stood still within the bound, by its command unless the
    # board was out of reach (then by that board's watchdog); the grip is held.
    timed = [f for f in FINGERS if f not in fault.watchdog_stops] or FINGERS
    reaction_s = watch.reaction_s(timed)
    print(
        f"\n{fault.name}: rollers {'/'.join(timed)} stopped {reaction_s * 1000:.1f} ms after"
        f" the fault (A {1000 * (watch.stopped_at['A'] - watch.injected_at):.1f} ms,"
        f" B {1000 * (watch.stopped_at['B'] - watch.injected_at):.1f} ms;"
        f" by watchdog: {[f for f in FINGERS if watch.by_watchdog[f]] or 'none'}),"
        f" run ended {(ended_at - watch.injected_at) * 1000:.0f} ms after it;"
        f" {result.ticks} ticks; {result.message}; safe stop problems:"
        f" {result.safe_stop_problems or 'none'}"
    )
    assert reaction_s < fault.within_s
    assert watch.by_watchdog == {f: f in fault.watchdog_stops for f in FINGERS}
    for finger, servo_id in SERVO_IDS.items():
        held = rig.servo_bus.servo(servo_id).torque_enabled
        assert held == (servo_id not in fault.torque_off), f"finger {finger}'s grip"
    if fault.unreachable is None:
        assert result.safe_stop_problems == []
    else:
        assert result.safe_stop_problems
        for problem in result.safe_stop_problems:
            assert fault.unreachable in problem, result.safe_stop_problems


# --- the other tests -----------------------------------------------------------------------


def test_a_tree_runs_on_the_emulated_rig_through_the_real_drivers(rig):
    result = run(rig, timeout_s=10.0)
    assert result.outcome == "success", result.message
    assert result.safe_stop_problems == []
    # t01 rolls A for 0.5 s at 2 rad/s, then both 45 deg the opposite ways: the boards'
    # roller motors turned that far through the 331:1 gears.
    roller_a = rig.boards["A"].state().motors[ROLLER].position_rad / 331.0
    roller_b = rig.boards["B"].state().motors[ROLLER].position_rad / 331.0
    assert abs(roller_a - roller_b) == pytest.approx(1.0 + math.pi / 2, abs=0.15)


def test_a_failed_start_up_check_ends_the_run_before_anything_moves(rig):
    edit_hardware_file(rig, servo_bus={"servo_id_B": 7})
    result = run(rig, timeout_s=5.0)
    assert result.outcome == "fault" and result.exit_code == 3
    assert result.message.startswith("start-up check failed:")
    assert "ID 7" in result.message and result.ticks == 0
    assert not rig.servo_bus.servo(1).torque_enabled, "a servo was switched on"


@pytest.mark.parametrize("mid_read", [False, True], ids=["between-ticks", "mid-servo-read"])
def test_ctrl_c_stops_trrg_run_in_the_safe_stop_with_one_message(rig, tmp_path, mid_read):
    """Ctrl-C, and Ctrl-C while a tick waits for the servos' replies (the bus silent for a
    moment, so the sync read waits): neither leaves the bus refusing the safe stop."""
    (tree_file := tmp_path / "keep_rolling.yaml").write_text(KEEP_ROLLING)
    # trrg-run is a second process here, on the same two cores as the emulators: a reply
    # may wait for a core longer than the in-process tests allow, and a late one would end
    # the run in a driver fault before Ctrl-C comes. The silence below stays shorter than
    # the timeout, so that the read is still waiting when the signal arrives.
    edit_hardware_file(
        rig,
        servo_bus={"timeout_s": 0.2},
        motor_boards={"timeout_s": 0.2, "watchdog_s": 0.5},
    )
    command = [TRRG_RUN, tree_file, "--backend", "hardware", "--hardware", rig.hardware_file]
    process = subprocess.Popen(
        [*map(str, command), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:

        def interrupt(rig) -> float:
            if mid_read:
                rig.servo_bus.silence_bus()
                time.sleep(0.03)  # the next tick's sync read waits (up to its 200 ms)
            sent_at = time.perf_counter()
            process.send_signal(signal.SIGINT)
            rig.servo_bus.silence_bus(False)  # the safe stop's packets are answered
            return sent_at

        watch = Watch(rig, interrupt, timeout_s=20.0).start()
        watch.injected.wait(watch.startup_s + 5.0)  # Ctrl-C sent (or the watch gave up)
        if watch.injected_at is None:
            process.kill()  # the watch's error, with what the run said, is the failure
        out, err = process.communicate(timeout=30.0)
        ended_at = time.perf_counter()
        watch.join(out + err)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    output = out + err
    print(
        f"\nCtrl-C{' mid-read' if mid_read else ''}: rollers stopped"
        f" {watch.reaction_s() * 1000:.1f} ms after SIGINT,"
        f" trrg-run exited {(ended_at - watch.injected_at) * 1000:.0f} ms after it"
    )
    assert process.returncode == 3, output
    assert "Traceback" not in output, output
    assert output.count("interrupted") == 1, output
    assert "ABORTED (exit code 3)" in out and "interrupted (Ctrl-C)" in out, output
    assert "safe stop: ok" in out, output
    assert watch.reaction_s() < 0.1
    assert watch.by_watchdog == {"A": False, "B": False}, "the safe stop did not stop them"
    assert all(rig.servo_bus.servo(i).torque_enabled for i in SERVO_IDS.values())


def test_trrg_run_with_the_hardware_backend_needs_its_hardware_file():
    done = subprocess.run(
        [TRRG_RUN, str(T01), "--backend", "hardware"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert done.returncode == 2, done.stderr
    assert "--hardware FILE" in done.stderr and "Traceback" not in done.stderr
