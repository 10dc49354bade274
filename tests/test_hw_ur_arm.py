"""The UR5e driver against the UR controller emulator, through the real ur_rtde clients.

Each test starts its own emulator subprocess on its own 127.0.0.x (ur_rtde's ports are
fixed); `RTDEReceiveInterface`, `RTDEControlInterface` and `DashboardClient` connect to
it unchanged. Every test ends with no emulator process, no extra OS thread or file
descriptor in this process, and the emulator's ports free again.
"""

from __future__ import annotations

import gc
import itertools
import math
import os
import socket
import threading
import time

import numpy as np
import pytest
import rtde_control
from leftovers import children_of

from trrg_bt.drivers.hardware.emulators.ur_controller import PORTS
from trrg_bt.drivers.hardware.emulators.ur_controller_process import URControllerEmulator
from trrg_bt.drivers.hardware.ur_arm import URArm
from trrg_bt.errors import DriverFault, StartupError
from trrg_bt.hal.arm import Pose
from trrg_bt.hand_model.rotations import rotate_about_z, rotation_matrix

START = Pose((0.40, 0.0, 0.40), (math.pi, 0.0, 0.0))
_hosts = (f"127.0.0.{i}" for i in itertools.count(10))


def _ports_free(host: str) -> bool:
    """Nothing listens on the emulator's ports at `host` (bound as the emulator binds)."""
    for port in PORTS:
        with socket.socket() as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((host, port))
            except OSError:
                return False
    return True


def _os_threads() -> int:
    return len(os.listdir("/proc/self/task"))


def _fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


@pytest.fixture
def host() -> str:
    """A loopback address whose controller ports are all free, from 127.0.0.10 up."""
    for _ in range(200):
        candidate = next(_hosts)
        if _ports_free(candidate):
            return candidate
    raise RuntimeError("no free 127.0.0.x address")


@pytest.fixture
def clean():
    """No thread, fd or child process outlives the test."""
    threads, os_threads, fds = set(threading.enumerate()), _os_threads(), _fds()
    children = set(children_of())
    yield
    gc.collect()  # a fault's traceback may still hold an interface (ur_rtde frees its fds)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and (_os_threads() > os_threads or _fds() - fds):
        time.sleep(0.02)
    assert set(threading.enumerate()) <= threads
    assert _os_threads() <= os_threads, "an OS thread (ur_rtde's?) is still running"
    assert not (_fds() - fds), "a file descriptor (socket?) is still open"
    assert set(children_of()) <= children, "a child process (an emulator?) is left"


@pytest.fixture
def emulator(host, clean):
    """Start an emulator on `host` with options; closed (and its ports checked) after."""
    started: list[URControllerEmulator] = []

    def start(**options) -> URControllerEmulator:
        emu = URControllerEmulator(host, unlock_delay_s=0.0, **options).start()
        started.append(emu)
        return emu

    yield start
    for emu in started:
        emu.close()
        assert not emu.alive
    assert _ports_free(host)


@pytest.fixture
def arm_on(clean):
    """URArm instances made by the test, closed at its end (before the emulator)."""
    arms: list[URArm] = []

    def make(host: str, **options) -> URArm:
        arm = URArm(host, **options)
        arms.append(arm)
        return arm

    yield make
    for arm in arms:
        arm.close()


def _running_arm(emulator, arm_on, **options) -> tuple[URControllerEmulator, URArm]:
    emu = emulator()
    arm = arm_on(emu.host, **options)
    arm.open()
    arm.check()
    return emu, arm


def _wait(arm: URArm, done, timeout_s: float = 5.0, period_s: float = 0.01):
    """Tick `read()` until `done(state)`; the last state."""
    deadline = time.monotonic() + timeout_s
    while True:
        state = arm.read()
        if done(state):
            return state
        assert time.monotonic() < deadline, f"timed out; last state {state}"
        time.sleep(period_s)


def _tick_for(arm: URArm, seconds: float, period_s: float = 0.01):
    """Keep reading (kicking the watchdog, as the runner's ticks do) for `seconds`."""
    deadline = time.monotonic() + seconds
    state = arm.read()
    while time.monotonic() < deadline:
        time.sleep(period_s)
        state = arm.read()
    return state


def _gap_m(a: Pose, b: Pose) -> float:
    return float(np.linalg.norm(np.subtract(a.position_m, b.position_m)))


# --- start-up ----------------------------------------------------------------------------
def test_startup_check_passes_a_linear_move_reaches_its_target_and_stop_brakes_one(
    emulator, arm_on
):
    emu, arm = _running_arm(emulator, arm_on)
    assert emu.state()["program_running"]
    first = arm.read()
    assert _gap_m(first.tcp_pose, START) < 1e-9 and not first.moving

    with pytest.raises(ValueError, match="beyond the UR5e's 0.85 m reach"):
        arm.move_linear(Pose((0.9, 0.0, 0.3), START.rotation_rad), 0.1, 1.0)
    with pytest.raises(ValueError, match="speed_m_s must be a positive number"):
        arm.move_linear(START, 0.0, 1.0)
    target = Pose((0.45, 0.05, 0.35), (math.pi, 0.0, 0.0))
    arm.move_linear(target, 0.25, 1.2)  # asynchronous: returns while the arm moves
    assert arm.read().moving
    state = _wait(arm, lambda s: not s.moving)
    assert _gap_m(state.tcp_pose, target) < 1e-6
    assert np.allclose(emu.state()["tcp_pose"], target.as_list(), atol=1e-6)

    # stop() brakes a move short of its target, at once (an asynchronous stopL)
    arm.move_linear(Pose((0.45, 0.35, 0.35), target.rotation_rad), 0.25, 1.0)
    _wait(arm, lambda s: s.tcp_speed[1] > 0.2)
    t0 = time.monotonic()
    arm.stop(2.0)
    assert time.monotonic() - t0 < 0.1
    state = _wait(arm, lambda s: not s.moving)
    braking_m = 0.2**2 / (2 * 2.0)  # at least this from 0.2 m/s at 2 m/s^2
    assert 0.05 + braking_m < state.tcp_pose.position_m[1] < 0.2
    assert max(abs(v) for v in state.tcp_speed) < 1e-9

    arm.close()
    arm.close()  # twice is fine
    after = emu.state()
    assert not after["program_running"]  # stopScript ended ur_rtde's control script
    assert after["connections"]["rtde"] == 0 and after["connections"]["dashboard"] == 0


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        ({"remote_control": False}, "switch the teach pendant to Remote Control"),
        ({"protective_stop": True}, "unlock the protective stop"),
        ({"robot_mode": "POWER_OFF"}, "power it on and release the brakes"),
    ],
    ids=["local-control", "protective-stop", "powered-off"],
)
def test_startup_check_names_what_is_wrong_and_how_to_fix_it(emulator, arm_on, options, expected):
    emu = emulator(**options)
    arm = arm_on(emu.host)
    arm.open()
    with pytest.raises(StartupError, match=expected):
        arm.check()
    assert emu.state()["scripts_received"] == 0  # nothing was started on the robot


def test_open_fails_fast_when_no_controller_answers(host, arm_on):
    arm = arm_on(host, connect_timeout_s=0.5)
    t0 = time.monotonic()
    with pytest.raises(StartupError, match="no dashboard server answers"):
        arm.open()
    assert time.monotonic() - t0 < 1.0


def test_open_is_bounded_when_rtde_accepts_but_never_answers(emulator, arm_on):
    # ur_rtde's constructor would wait forever (holding the GIL) on this controller.
    emu = emulator(silent_rtde=True)
    arm = arm_on(emu.host, connect_timeout_s=0.5)
    t0 = time.monotonic()
    with pytest.raises(StartupError, match="RTDE .* does not answer within 0.5 s"):
        arm.open()
    assert time.monotonic() - t0 < 1.5


# --- commands ----------------------------------------------------------------------------
def test_speed_linear_moves_at_the_twist_then_stop_brakes(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on)
    with pytest.raises(ValueError, match="6 finite numbers"):
        arm.speed_linear((0.1, 0.0, math.nan, 0.0, 0.0, 0.0), 1.0)
    arm.speed_linear((3.0, 0.0, 0.0, 0.0, 0.0, 0.0), 50.0)  # clipped: 1 m/s at 5 m/s^2
    assert _tick_for(arm, 0.3).tcp_speed[0] == pytest.approx(1.0, abs=1e-9)
    arm.speed_linear((0.05, 0.0, 0.0, 0.0, 0.0, 0.0), 5.0)
    _wait(arm, lambda s: abs(s.tcp_speed[0] - 0.05) < 1e-9)
    arm.stop(20.0)
    start = _wait(arm, lambda s: not s.moving).tcp_pose.position_m[0]

    arm.speed_linear((0.05, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5)
    state = _wait(arm, lambda s: abs(s.tcp_speed[0] - 0.05) < 1e-9)
    assert state.moving
    _tick_for(arm, 0.2)
    arm.stop(0.5)  # returns at once; the twist ramps down at 0.5 m/s^2
    stopped = _wait(arm, lambda s: not s.moving)
    assert max(abs(v) for v in stopped.tcp_speed) < 1e-9
    travelled = stopped.tcp_pose.position_m[0] - start
    assert 0.01 < travelled < 0.05

    # a move after a twist: the driver ends the speed thread first (URScript allows one
    # thread to control the robot; the emulator stops the program otherwise)
    arm.speed_linear((0.0, 0.05, 0.0, 0.0, 0.0, 0.0), 0.5)
    _wait(arm, lambda s: s.tcp_speed[1] > 0.04)
    target = Pose((0.40, 0.0, 0.40), START.rotation_rad)
    arm.move_linear(target, 0.25, 1.2)
    state = _wait(arm, lambda s: not s.moving)
    assert _gap_m(state.tcp_pose, target) < 1e-6
    assert emu.state()["program_running"]


def test_servo_pose_tracks_streamed_targets_at_most_at_the_speed_limit(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on, servo_period_s=0.01)
    target = START
    for tick in range(40):  # a target moving 1 mm per 10 ms tick along y
        target = Pose((0.40, 0.001 * (tick + 1), 0.40), START.rotation_rad)
        arm.read()
        arm.servo_pose(target)
        time.sleep(0.01)
    state = _wait(arm, lambda s: _gap_m(s.tcp_pose, target) < 1e-4, timeout_s=1.0)
    assert state.moving  # a servo target counts as moving until the next command

    far = Pose((0.40, 0.20, 0.40), START.rotation_rad)
    before = arm.read().tcp_pose
    arm.servo_pose(far)  # one setpoint: at most 1 m/s * 10 ms from where it was
    _tick_for(arm, 0.1)
    after = emu.state()["tcp_pose"]
    assert after[1] - before.position_m[1] == pytest.approx(0.01, abs=1e-6)
    arm.stop(2.0)
    assert not _wait(arm, lambda s: not s.moving).moving
    assert emu.state()["program_running"]


def test_rotate_wrist_turns_the_tcp_about_its_own_z_axis(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on)
    q_before = emu.state()["q"]
    arm.rotate_wrist(0.5, 1.0)
    assert arm.read().moving
    state = _wait(arm, lambda s: not s.moving)
    expected = rotation_matrix(START.rotation_rad) @ rotate_about_z(0.5)
    assert np.allclose(rotation_matrix(state.tcp_pose.rotation_rad), expected, atol=1e-6)
    assert _gap_m(state.tcp_pose, START) < 1e-9  # the TCP turns in place
    q_after = emu.state()["q"]
    assert q_after[5] - q_before[5] == pytest.approx(0.5, abs=1e-6)
    assert q_after[:5] == q_before[:5]

    with pytest.raises(ValueError, match="beyond its \\+-2 pi range"):
        arm.rotate_wrist(6.0, 1.0)  # 0.5 + 6.0 > 2 pi


def test_the_emulator_keeps_urscripts_one_thread_controls_the_robot_rule(emulator, clean):
    # ur_rtde's speedL runs in its control script's speed thread and loops until
    # speedStop; an asynchronous moveL meanwhile starts a move thread, and URScript stops
    # the program: "Another thread is already controlling the robot". (URArm ends the
    # twist first, as test_speed_linear_... shows.)
    emu = emulator()
    control = rtde_control.RTDEControlInterface(emu.host, 500.0)
    try:
        assert control.speedL([0.02, 0.0, 0.0, 0.0, 0.0, 0.0], 0.5, 0.0)
        time.sleep(0.05)
        control.moveL(START.as_list(), 0.1, 1.0, True)
        time.sleep(0.05)
        state = emu.state()
        assert not state["program_running"]
        assert any("Another thread is already controlling" in e for e in state["events"])
    finally:
        del control  # ur_rtde's destructor disconnects


# --- faults ------------------------------------------------------------------------------
def test_a_protective_stop_during_motion_raises_driver_fault(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on)
    arm.move_linear(Pose((0.40, 0.30, 0.40), START.rotation_rad), 0.25, 1.0)
    _wait(arm, lambda s: s.tcp_speed[1] > 0.1)
    emu.protective_stop("test collision")
    t0 = time.monotonic()
    with pytest.raises(DriverFault, match="protective stop") as fault:
        _wait(arm, lambda s: False, timeout_s=1.0)
    assert time.monotonic() - t0 < 0.2
    assert "unlock the protective stop" in str(fault.value)
    arm.stop()  # the safe stop's call: the arm has halted already, nothing to do
    with pytest.raises(DriverFault, match="protective stop"):
        arm.move_linear(START, 0.1, 1.0)


def test_the_controller_vanishing_raises_driver_fault_within_a_tick_or_two(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on)
    arm.speed_linear((0.02, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5)
    arm.read()
    emu.kill()
    t0 = time.monotonic()
    with pytest.raises(DriverFault, match="RTDE .*connection is lost"):
        _wait(arm, lambda s: False, timeout_s=2.0)
    assert time.monotonic() - t0 < 0.3
    with pytest.raises(DriverFault, match="connection is lost"):
        arm.stop()


def test_a_hung_controller_raises_driver_fault(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on, stale_s=0.2)
    arm.speed_linear((0.02, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5)
    arm.read()
    emu.freeze()  # SIGSTOP: its sockets stay open and silent
    t0 = time.monotonic()
    with pytest.raises(DriverFault, match="no new RTDE data"):
        _wait(arm, lambda s: False, timeout_s=2.0)
    assert 0.2 <= time.monotonic() - t0 < 0.6
    with pytest.raises(DriverFault, match="no new RTDE data"):
        arm.stop()  # nothing is sent over a hung link
    emu.kill()  # power-cycled; else closing waits out ur_rtde's 2.5 s read deadline


def test_the_watchdog_stops_the_arm_when_reads_stop(emulator, arm_on):
    emu, arm = _running_arm(emulator, arm_on, watchdog_hz=10.0)
    arm.speed_linear((0.05, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5)
    arm.read()
    time.sleep(0.4)  # this process hangs: no read() kicks the watchdog for 0.4 s
    state = emu.state()
    assert not state["program_running"]
    assert any("RTDE watchdog" in event for event in state["events"])
    time.sleep(0.1)
    assert max(abs(v) for v in emu.state()["tcp_speed"]) < 1e-9  # the arm has stopped
    with pytest.raises(DriverFault, match="control script stopped running"):
        arm.read()
