"""`trrg-calibrate ... --backend hardware`: the calibration stages on the real hand's path,
against an emulated rig whose cameras stream what the simulator's tactile cameras render
in its calibration scenes, with a scripted person doing what the prompts ask (presenting
the next checkerboard view, mounting the tool, clearing the rollers, placing the ball on
the roller it names, reading the force gauge).

The images are rendered once per session, offline: the checkerboard scene's views and ball
presses at the places the photometric stage asks for (with the simulator's reference load
cell standing in for the gauge). The emulated cameras then show, at each moment, what the
rig is doing: the press whose force the emulated servo pushes with, or while the rollers
roll, the untouched gel rendered as the simulator's camera renders it, at the emulated
roller's angle.
"""

from __future__ import annotations

import dataclasses
import io
import itertools
import math
import re
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import yaml
from leftovers import listening_ports

from trrg_bt.drivers.hardware.emulators.rig import CLOSED_RAD, OPENING_SIGN, SERVO_IDS, EmulatedRig
from trrg_bt.drivers.hardware.emulators.ur_controller import PORTS as UR_PORTS
from trrg_bt.drivers.sim.backend import SimBackend
from trrg_bt.drivers.sim.harness import make_sim, scene_config
from trrg_bt.drivers.sim.tactile.camera import shared_renderer
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.backend import BackendOptions
from trrg_bt.hal.tick_loop import TICK_S, tick
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.linkages import ROLLER_GEAR_RATIO, BaseLinkage
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import make_backend
from trrg_bt.runtime.safe_stop import safe_stop
from trrg_bt.sensors.calibration import procedures
from trrg_bt.sensors.calibration.camera import CameraCalibration
from trrg_bt.sensors.calibration.directory import CAMERA_FILE, SensorCalibration
from trrg_bt.sensors.calibration.guided import GuidedProcedures
from trrg_bt.sensors.calibration.procedures import SHEAR_PRESS_N, SHEAR_STEPS_M
from trrg_bt.sensors.calibration.stages import calibrate
from trrg_bt.sensors.pipeline import TactilePipeline
from trrg_bt.tools.cli import calibrate_main

VIEWS = 20  # the checkerboard scene: views 0 and 1 the tool's positions, then free views
CAMERA_RATE_HZ = 20.0  # the reference roll slows to 1.9 deg a frame; two encoders at 30 fps
# would take half of a shared core
PLACES_MM = ((-8.0, -2.0), (8.0, 2.0))  # fewer presses than a lab makes, to keep it short
FORCES_N = (6.0, 12.0)
CONTACT_GRIP_M = 0.003  # the ball's pole is 3 mm past the mid-plane: the finger stops there
NEAR_DUPLICATE_SHIFT_PX = 6
# The emulators share this process, and two cores with whatever else runs: replies may
# take 200 ms, the boards wait a second for a command and the arm half a second for a read
# (the hardware file's defaults: 20 ms, 100 ms, 100 ms); what is under test here is the
# calibration, not the timing.
LOADED_MACHINE = {
    "servo_bus": {"timeout_s": 0.2},
    "motor_boards": {"timeout_s": 0.2, "watchdog_s": 1.0},
    "arm": {"watchdog_hz": 2.0},
    "cameras": {"stall_s": 1.0},
    "pacing": {"overruns_to_stop": 1000},
}
_hosts = (f"127.0.0.{i}" for i in itertools.count(230))


# --- what the simulator renders, once per session -----------------------------------------


@dataclass
class PressImages:
    """A ball at one place of a roller: the frame before the finger closes, and the frame
    pressed with each grip force (N)."""

    untouched: np.ndarray
    pressed: dict[float, np.ndarray]


@dataclass
class ShearImages:
    """The ball pressed with SHEAR_PRESS_N, then the hand pushed by each of SHEAR_STEPS_M:
    the frames, and the load cell's tangential force (N) at each."""

    press: PressImages
    pushed: list[np.ndarray]
    tangential_n: list[float]


@dataclass
class SimImages:
    board_views: dict[str, list[np.ndarray]]
    presses: dict[str, list[PressImages]]  # per place of PLACES_MM
    shear: dict[str, ShearImages]


def _board_views() -> dict[str, list[np.ndarray]]:
    backend = make_sim("calib_checkerboard", 0)
    try:
        backend.use_tactile_cameras()
        views: dict[str, dict[int, np.ndarray]] = {f: {} for f in FINGERS}
        last = {f: -1 for f in FINGERS}
        while any(len(v) < VIEWS for v in views.values()):
            for finger, frame in procedures.next_frames(backend, FINGERS, last).items():
                last[finger] = frame.sequence
                views[finger].setdefault(frame.sequence % VIEWS, frame.image)
    finally:
        backend.close()
    return {f: [views[f][k] for k in range(VIEWS)] for f in FINGERS}


def _ball_scene(finger: str, along_mm: float, around_mm: float) -> SimBackend:
    """The ball-press scene with the ball where it meets `finger`'s roller at (along,
    around) mm of its patch: for A the scene's along axis is the patch's and its height
    points to -v; the wrist turn that brings B to the ball flips both."""
    config = scene_config("calib_ball_press", 7)
    ball = config.objects[0]
    sign = 1.0 if finger == "A" else -1.0
    along_m = sign * along_mm / 1000
    height_m = -sign * around_mm / 1000 / 0.85  # the ball meets the barrel lower than its centre
    x, y, z = ball.center_m
    moved = dataclasses.replace(
        ball,
        center_m=(x, y + along_m - ball.along_roller_m, z + height_m - ball.height_m),
        along_roller_m=along_m,
        height_m=height_m,
    )
    config = dataclasses.replace(config, objects=(moved,))
    backend = SimBackend(BackendOptions(seed=7, scene="calib_ball_press", scene_config=config))
    backend.start()
    backend.use_tactile_cameras()
    if finger == "B":
        arm = backend.devices.arm
        arm.read()
        arm.rotate_wrist(math.pi, 1.5)
        tick(backend, TICK_S)
        while arm.read().moving:
            tick(backend, TICK_S)
    return backend


def _press_images(
    finger: str, along_mm: float, around_mm: float, forces_n: tuple[float, ...]
) -> PressImages:
    """The ball at (along, around) mm of `finger`'s patch, pressed with each force."""
    backend = _ball_scene(finger, along_mm, around_mm)
    try:
        return _pressed(backend, finger, forces_n)
    finally:
        backend.close()


def _pressed(backend: SimBackend, finger: str, forces_n: tuple[float, ...]) -> PressImages:
    untouched = procedures.settled_frame(backend, finger, 0.05).image
    hand = backend.devices.hand
    hand.read()
    pressed = {}
    for force_n in forces_n:
        hand.finger(finger).command_grip(0.0, force_n)
        pressed[force_n] = procedures.settled_frame(backend, finger, 0.6).image
    return PressImages(untouched, pressed)


def _shear_images(finger: str) -> ShearImages:
    """The simulator's shear procedure at the patch's middle: the ball pressed with
    SHEAR_PRESS_N, the hand pushed along the roller by each of SHEAR_STEPS_M."""
    backend = _ball_scene(finger, 0.0, 0.0)
    try:
        press = _pressed(backend, finger, (SHEAR_PRESS_N,))
        arm = backend.devices.arm
        start = arm.read().tcp_pose
        axis = rotation_matrix(start.rotation_rad)[:, 1]  # tool y: along the rollers
        pushed, tangential = [], []
        for step_m in SHEAR_STEPS_M:
            target = np.asarray(start.position_m) + step_m * axis
            arm.move_linear(Pose(tuple(target), start.rotation_rad), 0.01, 0.5)
            frame = procedures.settled_frame(backend, finger, 0.5)
            pushed.append(frame.image)
            reading = procedures.read_load_cell(backend, finger, frame.sequence)
            tangential.append(math.hypot(*reading.tangential_n))
        return ShearImages(press, pushed, tangential)
    finally:
        backend.close()


@pytest.fixture(scope="session")
def sim_images() -> SimImages:
    presses = {f: [_press_images(f, *place, FORCES_N) for place in PLACES_MM] for f in FINGERS}
    shear = {f: _shear_images(f) for f in FINGERS}
    return SimImages(_board_views(), presses, shear)


# --- the rig and the person ---------------------------------------------------------------
def _free_host() -> str:
    for _ in range(20):
        host = next(_hosts)
        if not listening_ports(host) & set(UR_PORTS):
            return host
    raise RuntimeError("no free 127.0.0.x address for the UR controller emulator")


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """An emulated rig and its hardware file, the calibration written under a fresh dir;
    afterwards none of its threads is left."""
    threads = set(threading.enumerate())
    root = tmp_path_factory.mktemp("hardware-calibration")
    rig = EmulatedRig(_free_host(), calibration_dir=root)
    for camera in rig.cameras.values():
        camera.rate_hz = CAMERA_RATE_HZ
    with rig:
        settings = yaml.safe_load(rig.hardware_yaml())
        for name, values in LOADED_MACHINE.items():
            settings.setdefault(name, {}).update(values)
        rig.hardware_file = root / "hardware.yaml"
        rig.hardware_file.write_text(yaml.safe_dump(settings, sort_keys=False))
        yield rig
    left = {t for t in set(threading.enumerate()) - threads if t.is_alive()}
    assert not left, f"threads left behind: {left}"


class PressSource:
    """A camera's view of the ball on its roller: untouched until the emulated servo pushes
    on it, then the press rendered with the force nearest to the one it pushes with."""

    def __init__(self, rig: EmulatedRig, finger: str, images: PressImages):
        self.rig, self.finger, self.images = rig, finger, images
        self.linkage = BaseLinkage()
        self.link_rad = self.linkage.link_angle_rad(CONTACT_GRIP_M)

    def __call__(self, t_s: float) -> np.ndarray:
        servo = self.rig.servo_bus.servo(SERVO_IDS[self.finger])
        contact_rad = CLOSED_RAD + OPENING_SIGN[self.finger] * self.link_rad
        pushing = (
            abs(servo.present_position_rad - contact_rad) < 1e-3
            and abs(servo.present_current_a) > 0.05
        )
        if not pushing:
            return self.images.untouched
        force_n = self.linkage.force_from_current_n(abs(servo.present_current_a), self.link_rad)
        nearest = min(self.images.pressed, key=lambda f: abs(f - force_n))
        return self.images.pressed[nearest]


class RollSource:
    """A camera's view while its roller turns with nothing in contact, as the simulator's
    camera renders its slow-roll scene: the gel at the emulated roller's angle."""

    _render_lock = threading.Lock()  # one renderer for both cameras' threads

    def __init__(self, rig: EmulatedRig, finger: str):
        self.board = rig.boards[finger]
        self.finger = finger
        self.finger_index = FINGERS.index(finger)
        self.frames = itertools.count()

    def __call__(self, t_s: float) -> np.ndarray:
        angle_rad = self.board.state().motors[1].position_rad / ROLLER_GEAR_RATIO
        rng = np.random.default_rng([0, self.finger_index, next(self.frames)])
        with self._render_lock:  # the simulator's camera turns the gel by minus its angle
            return shared_renderer(self.finger).render(None, None, -angle_rad, rng, None)


@dataclass
class ScriptedPerson:
    """Does what the calibration says and asks, on the emulated rig."""

    rig: EmulatedRig
    images: SimImages
    said: list[str] = field(default_factory=list)
    free_views: dict[str, list[np.ndarray]] = field(default_factory=dict)
    place: dict[str, int] = field(default_factory=lambda: {f: 0 for f in FINGERS})
    pushes: dict[str, int] = field(default_factory=lambda: {f: 0 for f in FINGERS})

    def __post_init__(self) -> None:
        self.free_views = {f: list(self.images.board_views[f][2:]) for f in FINGERS}
        self.showing: dict[str, np.ndarray] = {}

    def show(self, finger: str, source, *, settle: bool = False) -> None:
        """Put `source` (an image, or a function of time) before `finger`'s camera; with
        `settle`, return once the camera has made two frames of it (the ball is placed
        before Enter is pressed)."""
        if not callable(source):
            image = self.showing[finger] = source
            source = lambda t_s: image  # noqa: E731
        camera = self.rig.cameras[finger]
        camera.frame_source = source
        published = camera.frames_published
        while settle and camera.frames_published < published + 2:
            time.sleep(0.005)

    def say(self, text: str) -> None:
        """Shows the next free view when told to hold the board, that a view was taken or
        that the board is held like one or not seen; after the first view is taken, that
        view moved by a few pixels first."""
        self.said.append(text)
        camera = re.match(
            r"camera ([AB]): (hold the|view (\d+) taken|the board is held like|no whole board)",
            text,
        )
        if not camera:
            return
        finger = camera.group(1)
        if camera.group(3) == "1":
            self.show(finger, np.roll(self.showing[finger], NEAR_DUPLICATE_SHIFT_PX, axis=1))
            return
        assert self.free_views[finger], f"camera {finger}: the person has no view left to show"
        self.show(finger, self.free_views[finger].pop(0))

    def ask(self, text: str) -> str:
        self.said.append(text)
        finger = (re.search(r"(?:camera|roller) ([AB])\b", text) or [None, None])[1]
        if "mount the calibration tool" in text:
            position = int(re.search(r"position (\d)", text).group(1))
            self.show(finger, self.images.board_views[finger][position - 1], settle=True)
        elif "nothing touches either roller" in text:
            for name in FINGERS:
                self.rig.servo_bus.world.clear_object(SERVO_IDS[name])
                self.show(name, RollSource(self.rig, name), settle=True)
        elif "put the calibration ball" in text:
            self._place_ball(finger, self.images.presses[finger][self.place[finger]])
            self.place[finger] += 1
        elif "force gauge's tip" in text:
            self._place_ball(finger, self.images.shear[finger].press)
        elif "type the force gauge's reading" in text:
            shear = self.images.shear[finger]
            k = self.pushes[finger]
            self.pushes[finger] += 1
            self.show(finger, shear.pushed[k], settle=True)
            return f"{shear.tangential_n[k]:.4f} N"
        return ""

    def _place_ball(self, finger: str, images: PressImages) -> None:
        link_rad = BaseLinkage().link_angle_rad(CONTACT_GRIP_M)
        contact_rad = CLOSED_RAD + OPENING_SIGN[finger] * link_rad
        world = self.rig.servo_bus.world
        world.set_object(SERVO_IDS[finger], contact_rad, closing=-OPENING_SIGN[finger])
        self.show(finger, PressSource(self.rig, finger, images), settle=True)


def _hardware_backend(rig: EmulatedRig):
    return make_backend(load_plugins(), "hardware", None, 0, 100.0, rig.hardware_file)


def _guided(rig, person, stages, **options) -> tuple[dict, list[str]]:
    """Run `stages` with the scripted person, as trrg-calibrate does: the dirs written and
    the lines reported."""
    backend = make_backend(load_plugins(), "hardware", None, 0, 100.0, rig.hardware_file)
    measure = GuidedProcedures(backend, person, **options)
    reported: list[str] = []
    try:
        measure.start(hand=stages != ("camera",))
        ids = {f: backend.sensor_id(f) for f in FINGERS}
        root = backend.calibration_root()
        dirs = calibrate(measure, "hardware", ids, stages, root, reported.append)
    finally:
        measure.stop()
        if measure.hand_live:
            assert not safe_stop(backend.devices)
        backend.close()
    return dirs, reported


@pytest.fixture(scope="module")
def camera_run(rig, sim_images):
    person = ScriptedPerson(rig, sim_images)
    dirs, reported = _guided(rig, person, ("camera",))
    return dirs, person.said, reported


@pytest.fixture(scope="module")
def reference_run(rig, sim_images, camera_run, monkeypatch_module):
    """`trrg-calibrate reference` through the CLI, its one prompt answered on stdin."""
    ScriptedPerson(rig, sim_images).ask("nothing touches either roller")
    out, err = io.StringIO(), io.StringIO()
    monkeypatch_module.setattr("sys.stdin", io.StringIO("\n"))
    monkeypatch_module.setattr("sys.stdout", out)
    monkeypatch_module.setattr("sys.stderr", err)
    code = calibrate_main(
        [
            "reference",
            "--backend",
            "hardware",
            "--hardware",
            str(rig.hardware_file),
            "--answers-on-stdin",
        ]
    )
    monkeypatch_module.undo()
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


@pytest.fixture(scope="module")
def photometric_run(rig, sim_images, reference_run):
    person = ScriptedPerson(rig, sim_images)
    dirs, reported = _guided(
        rig,
        person,
        ("photometric",),
        press_places_mm=PLACES_MM,
        place_forces_n=FORCES_N,
    )
    return dirs, person.said, reported


# --- camera ---------------------------------------------------------------------------------
def test_camera_views_are_counted_and_their_coverage_shown(camera_run):
    _, said, _ = camera_run
    for finger in FINGERS:
        taken = [line for line in said if line.startswith(f"camera {finger}: view ")]
        assert len(taken) >= 15
        assert re.search(r"view 1 taken \(1 of at least 15\); corners seen in \d of 9", taken[0])
        last = taken[-1].splitlines()
        assert len(last) == 4 and all(re.fullmatch(r"[#.]{3}", row) for row in last[1:])
        asked = [
            line for line in said if line.startswith(f"camera {finger}: mount the calibration tool")
        ]
        assert [re.search(r"position (\d)", line).group(1) for line in asked] == ["1", "2"]


def test_a_view_too_like_a_taken_one_is_not_taken(camera_run):
    _, said, _ = camera_run
    for finger in FINGERS:
        lines = [line for line in said if line.startswith(f"camera {finger}: ")]
        first = next(i for i, line in enumerate(lines) if "view 1 taken" in line)
        assert "held like view 1" in lines[first + 1]  # the board moved by a few pixels
        assert "view 2 taken" in lines[first + 2]


def test_the_fitted_camera_is_the_simulated_one(camera_run):
    """Over the sensing patch, the fitted camera puts the roller's surface where the
    simulator's optics, each finger's camera as mounted, do."""
    dirs, _, reported = camera_run
    geometry = RollerGeometry()
    u, v = np.meshgrid(np.linspace(-0.8, 0.8, 9) * geometry.u_max, np.linspace(-0.6, 0.6, 7))
    points = geometry.point(u, v).reshape(-1, 3)
    for finger in FINGERS:
        optics = shared_renderer(finger).optics
        truth, visible = optics.project_points(points)
        camera = CameraCalibration.load(dirs[finger] / CAMERA_FILE)
        error_px = np.linalg.norm(camera.project(points) - truth, axis=1)[visible]
        print(
            f"\n{finger}: reprojection {camera.reprojection_rms_px:.3f} px; patch points off"
            f" by {np.median(error_px):.2f} px (median), {error_px.max():.2f} px at most"
        )
        assert camera.reprojection_rms_px < 0.5
        assert camera.camera_matrix[0, 0] == pytest.approx(optics.lens.fx_px, rel=0.01)
        assert camera.camera_matrix[1, 1] == pytest.approx(optics.lens.fy_px, rel=0.01)
        assert error_px.max() < 2.0
    assert sum("reprojection" in line for line in reported) == 2


# --- reference and photometric ----------------------------------------------------------
def test_the_reference_stage_runs_from_the_command_line(reference_run, rig):
    code, out, err = reference_run
    print("".join(f"\n{line}" for line in err.splitlines() if "roll" in line))
    assert code == 0, err
    assert "nothing touches either roller" in err
    root = rig.calibration_dir
    for finger in FINGERS:
        assert f"{finger}: {root}" in out
    assert re.search(r"A: \d+ references", err) and re.search(r"B: \d+ references", err)


def test_the_pipeline_loads_what_the_stages_wrote(photometric_run, sim_images):
    dirs, said, reported = photometric_run
    for finger in FINGERS:
        calibration = SensorCalibration.load(dirs[finger], finger, "hardware")
        stiffness = calibration.stiffness
        print(
            f"\n{finger}: {len(calibration.reference)} references; normal"
            f" {stiffness.normal_n_per_mm:.2f} N/mm, shear {stiffness.shear_n_per_mm:.2f} N/mm"
        )
        # The simulated gel as the simulator's own calibration finds it: 15-17 N/mm normal
        # from 18 presses; from these 4 it comes out at 11-18. Its shear fit rests on pushes
        # of a few hundredths of a newton and scatters as much between the simulator's
        # own scenes (5-14 N/mm).
        assert 8.0 < stiffness.normal_n_per_mm < 25.0
        assert 1.0 < stiffness.shear_n_per_mm < 40.0
        pipeline = TactilePipeline(calibration)
        images = sim_images.presses[finger][1]
        pipeline.process(images.untouched, 0.0, 0, finger)
        frame = pipeline.process(images.pressed[FORCES_N[-1]], 0.1, 1, finger)
        assert frame.contact
        assert frame.contact_centroid_mm == pytest.approx(PLACES_MM[1], abs=2.0)
    places = [line for line in said if "pressed at" in line]
    assert len(places) == 2 * len(PLACES_MM)
    for line in places:
        found = [float(x) for x in re.findall(r"([+-][\d.]+) mm", line)[:2]]
        asked = [float(x) for x in re.search(r"asked ([+-][\d.]+), ([+-][\d.]+)", line).groups()]
        assert found == pytest.approx(asked, abs=2.0), line
        # the grip force from the servo's current through the linkage, as commanded
        forces = [float(x) for x in re.search(r"with ([\d., ]+) N", line).group(1).split(",")]
        assert forces == pytest.approx(FORCES_N, rel=0.05), line


def test_without_a_terminal_it_refuses_to_start(tmp_path, monkeypatch, capsys):
    hardware_file = tmp_path / "hw.yaml"
    hardware_file.write_text("version: 1\n")
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    code = calibrate_main(["camera", "--backend", "hardware", "--hardware", str(hardware_file)])
    assert code == 2
    err = capsys.readouterr().err
    assert "stdin is not a terminal" in err and "--answers-on-stdin" in err
    assert "Traceback" not in err


def test_a_stage_without_the_files_it_reads_stops_before_the_hand_starts(rig, tmp_path, capsys):
    command = ["photometric", "--backend", "hardware", "--hardware", str(rig.hardware_file)]
    code = calibrate_main([*command, "--dir", str(tmp_path), "--answers-on-stdin"])
    assert code == 2
    err = capsys.readouterr().err
    assert "no camera calibration" in err and "trrg-calibrate camera --backend hardware" in err
    assert all(camera.client_count == 0 for camera in rig.cameras.values())
