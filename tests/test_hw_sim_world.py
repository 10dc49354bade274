"""The emulated rig with the simulated world behind it (`EmulatedRig(world="sim")`,
`trrg-emulate --world sim`): the real drivers move the sim's joints and read them back
through the linkages, the sim's arm follows the UR emulator, the cameras stream the sim's
rendered gel, a world that fails silences the rig, nothing is left behind, and a tactile
tree runs end to end over the hardware backend.

MuJoCo and the gel renderer are slow to build and to run on two cores, so one rig serves
the device tests; the end-to-end run starts `trrg-emulate` in a process of its own, as a
lab would.
"""

from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from leftovers import children_of, listening_ports

from trrg_bt.drivers.hardware.backend import HardwareBackend
from trrg_bt.drivers.hardware.emulators.mjpeg_server import moving_pattern
from trrg_bt.drivers.hardware.emulators.rig import SERVO_IDS, EmulatedRig, main
from trrg_bt.drivers.hardware.emulators.sim_world import WorldFault
from trrg_bt.drivers.hardware.emulators.ur_robot import SAFETY_PROTECTIVE_STOP
from trrg_bt.drivers.hardware.servo_bus import BaseJointBus
from trrg_bt.drivers.sim.tactile.camera import shared_renderer
from trrg_bt.errors import DriverFault, StartupError
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.backend import BackendOptions
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.linkages import BaseLinkage
from trrg_bt.runtime.launch import LaunchOptions, launch
from trrg_bt.sensors.calibration.directory import CALIBRATION_DIR_ENV
from trrg_bt.sensors.tactile_sensor import TactileSensor

ROOT = Path(__file__).parents[1]
TRRG_EMULATE = Path(sys.executable).parent / "trrg-emulate"
CAMERA_RATE_HZ = 10.0  # what the tactile pipeline takes from both cameras on two cores


# --- what a rig leaves behind ----------------------------------------------------------------


class Leftovers:
    """Threads, child processes and fds of this process, and ports at `host`, made since."""

    def __init__(self, host: str):
        self.host = host
        self.threads, self.children = set(threading.enumerate()), children_of()
        self.fds = set(os.listdir("/proc/self/fd"))

    def assert_none(self, camera_ports: set[int]) -> None:
        gc.collect()  # a fault's traceback may still hold a socket or an interface
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and self._left():
            time.sleep(0.05)
        assert not set(threading.enumerate()) - self.threads, "threads left behind"
        assert not children_of() - self.children, "a child process is left"
        assert not set(os.listdir("/proc/self/fd")) - self.fds, "a file descriptor is open"
        assert not listening_ports(self.host), f"a port still listens on {self.host}"
        assert not listening_ports("127.0.0.1") & camera_ports, "a camera still listens"

    def _left(self) -> bool:
        return bool(
            set(threading.enumerate()) - self.threads
            or children_of() - self.children
            or set(os.listdir("/proc/self/fd")) - self.fds
        )


def _hardware_file(rig: EmulatedRig, directory: Path) -> Path:
    """The rig's hardware file, its reply timeouts longer: here the drivers share a process
    (and its GIL) with the world and its emulators."""
    settings = yaml.safe_load(rig.hardware_yaml())
    settings["servo_bus"]["timeout_s"] = settings["motor_boards"]["timeout_s"] = 0.25
    path = directory / "hardware.yaml"
    path.write_text(yaml.safe_dump(settings, sort_keys=False))
    return path


# The tests that start rigs of their own come first: the device tests' rig (a module
# fixture) would otherwise still be running beside them, on the same two cores.


# --- life and faults --------------------------------------------------------------------


def test_a_world_that_fails_silences_the_rig_and_its_stop_raises_the_fault(sim_calibrated):
    host = "127.0.0.141"
    leftovers = Leftovers(host)
    rig = EmulatedRig(host, world="sim", scene="empty")
    rig.start()
    camera_ports = {camera.port for camera in rig.cameras.values()}
    links = [rig.calibration_dir / "hardware" / rig.cameras[f].url / f for f in FINGERS]
    assert all(link.is_dir() for link in links)

    def diverged() -> None:
        raise DriverFault("simulator: the physics diverged (test)")

    rig.world.backend.check_faults = diverged
    deadline = time.monotonic() + 3.0
    while rig.world_error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert isinstance(rig.world_error, DriverFault)
    bus = BaseJointBus(rig.servo_bus.port_name, 1_000_000, dict(SERVO_IDS), timeout_s=0.05)
    bus.open()
    try:
        with pytest.raises(StartupError, match="did not answer a ping"):
            bus.check()
    finally:
        bus.close()
    with pytest.raises(WorldFault, match="physics diverged"):
        rig.stop()
    assert rig.world.backend is None, "MuJoCo was not freed"
    assert not any(link.exists() for link in links), "the calibration links are left"
    leftovers.assert_none(camera_ports)


def test_trrg_emulate_refuses_sim_settings_without_the_sim_world_and_unknown_scenes(capsys):
    assert main(["--scene", "pen"]) == 2
    assert "--world sim" in capsys.readouterr().err
    assert main(["--world", "sim", "--scene", "pne"]) == 2
    assert "'pen'" in capsys.readouterr().err


# --- end to end ------------------------------------------------------------------------------


@pytest.mark.slow
def test_pen_rotate_runs_over_the_emulated_rig_and_its_simulated_world(sim_calibrated, tmp_path):
    """trrg-emulate --world sim --scene pen in its own process (its cameras at 10 Hz: what
    the pipeline here takes of both), pen_rotate through the hardware backend in this one
    (a 2 s spin): it grasps, lifts and spins the pen by touch and succeeds; Ctrl-C then
    stops the rig cleanly and its calibration links go."""
    host = "127.0.0.142"
    out = tmp_path / "emulated_hardware.yaml"
    command = [TRRG_EMULATE, "--world", "sim", "--scene", "pen", "--host", host, "--out", out]
    command += ["--camera-rate-hz", str(CAMERA_RATE_HZ)]
    emulate = subprocess.Popen(
        list(map(str, command)), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        deadline = time.monotonic() + 60.0
        while not (out.exists() and "pacing:" in out.read_text()):
            assert emulate.poll() is None, emulate.stdout.read()
            assert time.monotonic() < deadline, "trrg-emulate did not write its hardware file"
            time.sleep(0.1)
        started = time.monotonic()
        result = launch(
            LaunchOptions(
                tree=ROOT / "trees" / "pen_rotate.yaml",
                backend="hardware",
                hardware_file=out,
                sets={"spin_duration_s": 2.0},
                timeout_s=30.0,
            )
        )
        wall_s = time.monotonic() - started
    finally:
        emulate.send_signal(signal.SIGINT)
        said, _ = emulate.communicate(timeout=20)
    print(
        f"\npen_rotate over the emulated rig: {result.outcome} in {result.ticks} ticks,"
        f" {result.overruns} overruns, {wall_s:.1f} s wall; {result.message}"
        f"\n{said.splitlines()[-1]}"
    )
    assert emulate.returncode == 0, said
    assert "held" in said.splitlines()[-1] and "x real time" in said
    assert result.outcome == "success", result.message
    assert result.ticks > 10 and result.safe_stop_problems == []
    settings = yaml.safe_load(out.read_text())
    root = Path(settings["calibration"]["dir"]) / "hardware"
    links = [root / settings["cameras"][f]["url"] for f in FINGERS]
    assert not any(link.exists() for link in links), "trrg-emulate left its calibration links"


# --- one rig for the device tests ------------------------------------------------------------


@pytest.fixture(scope="module")
def rig(tmp_path_factory, sim_calibration):
    """The pen scene behind an emulated rig, the hardware backend started on it and its
    tactile sensors (`rig.backend`, `rig.sensors`)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(CALIBRATION_DIR_ENV, str(sim_calibration))
        rig = EmulatedRig("127.0.0.140", world="sim", scene="pen", seed=0)
        with rig:
            directory = tmp_path_factory.mktemp("sim_rig")
            options = BackendOptions(hardware_file=_hardware_file(rig, directory))
            backend = HardwareBackend(options)
            rig.sensors = {f: TactileSensor(backend, f) for f in FINGERS}  # slow: before
            backend.start()  # the arm's watchdog is armed
            rig.backend = backend
            try:
                yield rig
            finally:
                backend.close()


def hold(backend: HardwareBackend, seconds: float) -> None:
    """Read and write the hand and read the arm every 10 ms for `seconds` of wall time."""
    hand, arm = backend.devices.hand, backend.devices.arm
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        hand.read()
        arm.read()
        hand.write()
        time.sleep(0.01)


def test_the_servos_start_where_the_sim_fingers_are(rig):
    state = rig.backend.devices.hand.read()
    world = rig.world.snapshot()
    for finger in FINGERS:
        assert state.fingers[finger].grip_position_m == pytest.approx(
            world.fingers[finger].grip_position_m,
            abs=2e-4,  # 4096 steps a turn of a 60 mm link
        )


def test_a_pivot_target_turns_the_sim_pivot_and_the_board_reports_it(rig):
    hand = rig.backend.devices.hand
    hand.read()
    hand.A.command_pivot(0.3)
    hold(rig.backend, 0.6)
    assert rig.world.snapshot().fingers["A"].pivot_rad == pytest.approx(0.3, abs=0.01)
    assert hand.read().fingers["A"].pivot_rad == pytest.approx(0.3, abs=0.01)
    assert rig.world.snapshot().fingers["B"].pivot_rad == pytest.approx(0.0, abs=0.01)
    hand.A.command_pivot(0.0)
    hold(rig.backend, 0.4)
    assert rig.world.snapshot().fingers["A"].pivot_rad == pytest.approx(0.0, abs=0.01)


def test_a_servo_goal_closes_the_sim_finger_and_it_stalls_on_the_pen_at_the_force_asked(rig):
    """The grip force a tree asks for becomes a goal current in the driver and the same force
    in the sim again (both through the four-bar's BaseLinkage); closed on the pen, the
    servo's current saturates at its goal current and the hand reads that force."""
    hand = rig.backend.devices.hand
    start = hand.read()
    for finger in FINGERS:
        hand.finger(finger).command_grip(0.0, 5.0)
    hold(rig.backend, 1.2)
    state = hand.read()
    world = rig.world.snapshot()
    linkage = BaseLinkage()
    for finger in FINGERS:
        closed_on_m = world.fingers[finger].grip_position_m
        assert 0.003 < closed_on_m < start.fingers[finger].grip_position_m - 0.005, "on the pen"
        assert world.fingers[finger].grip_force_n == pytest.approx(5.0, rel=0.05)
        assert state.fingers[finger].grip_force_n == pytest.approx(5.0, rel=0.08)
        servo = rig.servo_bus.servo(SERVO_IDS[finger])
        assert abs(servo.present_current_a) == pytest.approx(servo.goal_current_a, rel=0.08)
        link_rad = linkage.link_angle_rad(closed_on_m)
        assert servo.goal_current_a == pytest.approx(linkage.current_a(5.0, link_rad), rel=0.05)


def test_the_pen_the_servos_closed_on_is_felt_through_the_streamed_frames(rig):
    """The sim's frames through the emulated mjpg_streamer and the sim's calibration linked
    in for these cameras: the hardware backend's tactile sensors feel the grasped pen."""
    felt = {}
    for finger, sensor in rig.sensors.items():
        deadline = time.monotonic() + 3.0
        while finger not in felt and time.monotonic() < deadline:
            hold(rig.backend, 0.02)
            frame = sensor.poll(rig.backend.clock.now_s())
            if frame is not None and not frame.quality.stale:
                felt[finger] = frame
        assert finger in felt, f"no tactile frame from camera {finger}"
    for finger, frame in felt.items():
        assert frame.contact, f"finger {finger} feels nothing of the pen it holds"
        assert 0.5 < frame.normal_force_n < 20.0, (finger, frame.normal_force_n)


def test_a_ur_move_moves_the_sim_tcp(rig):
    """ur_rtde's moveL moves the UR emulator's TCP, and the sim's arm follows it there."""
    arm = rig.backend.devices.arm
    start = arm.read().tcp_pose
    x, y, z = start.position_m
    target = Pose((x, y, z + 0.02), start.rotation_rad)
    arm.move_linear(target, 0.1, 1.0)
    sim_z = []  # the sim's TCP height, every 50 ms until it has stood at the target
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        hold(rig.backend, 0.05)
        sim_z.append(rig.world.snapshot().tcp_pose.position_m[2])
        if not arm.read().moving and abs(sim_z[-1] - target.position_m[2]) < 1e-4:
            break
    said = f"sim z {sim_z}; the arm lost: {rig.world.arm_lost}; rate {rig.world.rate()}"
    assert arm.read().tcp_pose.position_m[2] == pytest.approx(z + 0.02, abs=1e-4), said
    assert sim_z[-1] == pytest.approx(z + 0.02, abs=1e-4), said
    assert any(z + 0.002 < h < z + 0.018 for h in sim_z), f"never seen on its way: {said}"


def test_the_cameras_stream_the_sims_gel_not_the_synthetic_pattern(rig):
    """Finger B's roller has not turned and touches nothing but the pen at the side of its
    patch: its frames are the sim's gel, close to its flat-gel render and far from the
    kinematic world's pattern."""
    camera = rig.backend.devices.cameras["B"]
    first = camera.latest()
    time.sleep(0.25)
    frame = camera.latest()
    assert frame.sequence > first.sequence, "no new frame in a quarter second"
    assert frame.image.shape == (480, 640, 3)
    flat = shared_renderer("B").render(None, None, 0.0, None, None).astype(float)
    pattern = moving_pattern()(frame.capture_time_s).astype(float)
    image = frame.image.astype(float)
    quiet = np.abs(image - flat).mean(axis=2) < 40  # the gel outside the pen's press
    assert quiet.mean() > 0.8
    assert np.abs(image - flat)[quiet].mean() < 6.0
    assert np.abs(image - pattern).mean() > 25.0


def test_the_hardware_file_allows_for_sharing_the_machine_with_the_world(rig, tmp_path):
    settings = yaml.safe_load(rig.hardware_yaml())
    assert settings["pacing"]["tick_budget_s"] > 0.1
    assert settings["arm"]["watchdog_hz"] < 10
    assert settings["cameras"]["stall_s"] >= 0.5
    links = [
        rig.calibration_dir / "hardware" / rig.cameras[f].url / f / "reference.npz" for f in FINGERS
    ]
    assert all(link.is_symlink() and link.exists() for link in links)


def test_a_push_on_the_hand_past_the_scenes_limit_stops_the_ur_emulator_protectively(rig):
    """The pen held in the air weighs on the rollers; with the limit below its weight the
    sim's push on the hand puts the UR emulator (not only the sim's arm) into its stop."""
    limit_n = rig.world.protective_stop_force_n
    rig.world.protective_stop_force_n = 0.01
    try:
        deadline = time.monotonic() + 3.0
        while rig.arm.state()["safety_mode"] != SAFETY_PROTECTIVE_STOP:
            assert time.monotonic() < deadline, "the UR emulator was not stopped"
            time.sleep(0.02)
    finally:
        rig.world.protective_stop_force_n = limit_n
    events = " ".join(rig.arm.state()["events"])
    assert "the hand pushed on the simulated world with" in events
    with pytest.raises(DriverFault, match="protective stop"):
        hold(rig.backend, 0.2)
