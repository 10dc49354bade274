"""A whole TRRG rig emulated on this machine, for dry runs of the hardware backend with no
hardware: the base servos' Dynamixel bus and both motor boards on ptys, a UR controller
in a subprocess on its own loopback address, both tactile cameras as mjpg_streamer
servers; and the hardware file that points at them.

Two worlds can stand behind them:

- `kinematic` (the default): the servos follow their goals at their profile speed
  (stalling at an object's width when one is set), the boards' motors follow their
  targets, the arm's TCP moves as commanded, and the cameras stream a synthetic pattern,
  so trees that read touch have nothing to feel;
- `sim`: a simulator scene paced to the wall clock (`sim_world.SimWorld`): the servos and
  motors move the sim's joints and report theirs, the sim's arm follows the UR emulator,
  and the cameras stream the sim's rendered tactile frames. The sim's tactile calibration
  (made once, as for `trrg-run --backend sim`) is linked in where the pipeline looks for
  these cameras' calibration, and removed when the rig stops. The hardware file it prints
  allows for sharing this machine with the world (`SIM_WORLD_SETTINGS`).

    trrg-emulate [--host 127.0.0.10] [--out emulated_hardware.yaml]
                 [--world sim --scene pen [--seed 0] [--camera-rate-hz 10]]

starts it all and prints the hardware file; `trrg-run TREE --backend hardware --hardware
emulated_hardware.yaml` then runs against it until trrg-emulate is stopped (Ctrl-C). A
simulated world that cannot hold real time says what rate it holds; one that fails ends
trrg-emulate with exit code 3 (its emulators go silent first, so a run safe-stops).
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import signal
import sys
import tempfile
import time
from pathlib import Path

from trrg_bt.drivers.hardware.config import BaseJointSettings
from trrg_bt.drivers.hardware.emulators.mjpeg_server import MJPEGServer
from trrg_bt.drivers.hardware.emulators.motor_board import MotorBoardEmulator
from trrg_bt.drivers.hardware.emulators.servo_bus import ServoBusEmulator, ServoSpec
from trrg_bt.drivers.hardware.emulators.ur_controller_process import (
    EmulatorError,
    URControllerEmulator,
)
from trrg_bt.errors import UsageError
from trrg_bt.hand_model.limits import FINGERS

SERVO_IDS = {"A": 1, "B": 2}
BOARD_IDS = {"A": 1, "B": 2}
CLOSED_RAD = math.pi  # both servos' angle at full close, as the hardware file says
OPENING_SIGN = {"A": 1, "B": -1}  # the fingers mirror each other
START_LINK_RAD = 0.6  # the fingers start open: 34 mm from the mid-plane each
WORLDS = ("kinematic", "sim")
# With the simulated world, the world, its emulators and the run's perception pipeline share
# this machine's cores: replies and frames come later, and ticks that process a frame take
# longer, than on the real hand. The hardware file it prints allows for that.
SIM_WORLD_SETTINGS = {
    "servo_bus": {"timeout_s": 0.1},
    "motor_boards": {"timeout_s": 0.1, "watchdog_s": 1.0},
    "arm": {"watchdog_hz": 1.0},
    "cameras": {"stall_s": 1.0},
    "pacing": {"tick_budget_s": 0.5, "overruns_to_stop": 50},
}
RATE_REPORT_S = 10.0  # trrg-emulate reports the rate a slow simulated world held this often


class EmulatedRig:
    """Every device of the hand, arm and cameras, emulated; a context manager.

    `world` is "kinematic" or "sim" (then `scene` and `seed` choose the simulator's scene;
    UsageError for a scene it does not know). The hardware file names `trrg-emulated` in
    `calibration_dir` (the system's temporary folder by default) as its calibration folder;
    the sim world links the sim sensors' calibration there.
    """

    def __init__(
        self,
        host: str = "127.0.0.10",
        calibration_dir: str | Path | None = None,
        *,
        world: str = "kinematic",
        scene: str = "empty",
        seed: int = 0,
        camera_rate_hz: float | None = None,
    ):
        if world not in WORLDS:
            raise ValueError(f"no world '{world}': the worlds are {', '.join(WORLDS)}")
        self.host = host
        self.calibration_dir = Path(calibration_dir or tempfile.gettempdir()) / "trrg-emulated"
        self.world = None
        self.world_error: BaseException | None = None
        self._linked: list[Path] = []  # calibration links and folders made, to remove
        if world == "sim":
            from trrg_bt.drivers.hardware.emulators.sim_world import SimWorld

            joints = {
                f: BaseJointSettings(closed_rad=CLOSED_RAD, opening_sign=OPENING_SIGN[f])
                for f in FINGERS
            }
            self.world = SimWorld(
                scene,
                seed,
                servo_ids=SERVO_IDS,
                joints=joints,
                camera_rate_hz=camera_rate_hz,
                on_fault=self._world_failed,
            )
            servos = [
                ServoSpec(servo_id, position_rad=self.world.servo_start_rad(f))
                for f, servo_id in SERVO_IDS.items()
            ]
            self.servo_bus = ServoBusEmulator(servos, world=self.world.servo_world)
            self.boards = {
                f: MotorBoardEmulator(BOARD_IDS[f], motors=self.world.finger_motors(f))
                for f in FINGERS
            }
            self.arm = URControllerEmulator(host, start_pose=self.world.start_tcp_pose)
            self.world.follow_arm(self.arm)
            self.cameras = {f: self._sim_camera(f) for f in FINGERS}
        else:
            servos = [
                ServoSpec(servo_id, position_rad=CLOSED_RAD + OPENING_SIGN[f] * START_LINK_RAD)
                for f, servo_id in SERVO_IDS.items()
            ]
            self.servo_bus = ServoBusEmulator(servos)
            self.boards = {f: MotorBoardEmulator(BOARD_IDS[f]) for f in FINGERS}
            self.arm = URControllerEmulator(host)
            self.cameras = {f: MJPEGServer(host="127.0.0.1") for f in FINGERS}
        self._started: list = []

    def start(self) -> EmulatedRig:
        try:
            for device in (self.servo_bus, *self.boards.values(), self.arm, *self.cameras.values()):
                device.start()
                self._started.append(device)
            if self.world is not None:
                self._link_sim_calibration()
                self.world.start()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Stop the world and every emulator started, last first; safe to call twice.

        Raises:
            WorldFault: the simulated world had failed while the rig ran.
        """
        fault = None
        if self.world is not None:
            try:
                self.world.stop()
            except RuntimeError as error:  # the world's fault, raised once all is stopped
                fault = error
        while self._started:
            device = self._started.pop()
            (device.close if isinstance(device, URControllerEmulator) else device.stop)()
        self._unlink_sim_calibration()
        if fault is not None:
            raise fault

    def __enter__(self) -> EmulatedRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def hardware_yaml(self) -> str:
        """The hardware file of this rig."""
        extra = SIM_WORLD_SETTINGS if self.world is not None else {}

        def inline(section: str) -> str:  # more keys of a one-line section
            return "".join(f", {k}: {v}" for k, v in extra.get(section, {}).items())

        def block(section: str) -> str:  # more keys of a section of indented lines
            return "".join(f"  {k}: {v}\n" for k, v in extra.get(section, {}).items())

        boards = "".join(
            f'  {f}: {{url: "{self.boards[f].port}", board_id: {BOARD_IDS[f]}}}\n' for f in FINGERS
        )
        cameras = "".join(f'  {f}: {{url: "{self.cameras[f].url}"}}\n' for f in FINGERS)
        joints = "".join(
            f"  {f}: {{closed_rad: {CLOSED_RAD!r}, opening_sign: {OPENING_SIGN[f]}}}\n"
            for f in FINGERS
        )
        text = "# An emulated TRRG rig (trrg-emulate): every port below is on this machine.\n"
        if self.world is not None:
            text += (
                f"# Behind it: the simulator's scene '{self.world.scene}', seed"
                f" {self.world.seed}, paced to the wall clock, its cameras at"
                f" {self.world.camera_rate_hz:g} Hz.\n# The world shares this machine with the"
                " run: the timeouts, watchdogs and tick budget below allow for it.\n"
            )
        text += (
            "version: 1\n"
            f"servo_bus: {{port: {self.servo_bus.port_name}, baud_rate: 1000000,"
            f" servo_id_A: {SERVO_IDS['A']}, servo_id_B: {SERVO_IDS['B']}{inline('servo_bus')}}}\n"
            f"motor_boards:\n{boards}{block('motor_boards')}"
            f"arm: {{host: {self.host}{inline('arm')}}}\n"
            f"cameras:\n{cameras}{block('cameras')}"
            f"base_joints:\n{joints}"
            f"calibration: {{dir: {self.calibration_dir}}}\n"
        )
        if "pacing" in extra:
            text += f"pacing: {{{inline('pacing').removeprefix(', ')}}}\n"
        return text

    # --- the simulated world -------------------------------------------------------------
    def _sim_camera(self, finger: str) -> MJPEGServer:
        """A camera streaming the sim's frames of `finger` at the sim camera's rate."""
        from trrg_bt.drivers.sim.tactile.gel_image import MJPG_STREAMER_QUALITY

        world = self.world
        return MJPEGServer(
            world.frame_source(finger),
            host="127.0.0.1",
            rate_hz=world.camera_poll_hz,
            jpeg_quality=MJPG_STREAMER_QUALITY,
            timestamp_clock=world.frame_stamp(finger),
        )

    def _world_failed(self, error: BaseException) -> None:
        """The world's thread failed: every emulator goes silent, as a dead rig would."""
        self.world_error = error
        self.servo_bus.silence_bus()
        for board in self.boards.values():
            board.stop_answering()
        for camera in self.cameras.values():
            camera.stall()

    def _link_sim_calibration(self) -> None:
        """Link the sim sensors' calibration files (calibrating them first if need be) to
        where the hardware backend's pipeline looks for these cameras' calibration: under
        the hardware file's calibration folder."""
        from trrg_bt.runtime.launch import scene_opener
        from trrg_bt.sensors.calibration.directory import sensor_dir

        world = self.world
        sim = world.backend
        sensor_type = world.plugins.sensors[sim.tactile_sensor]
        if not sensor_type.calibrated(sim):
            sensor_type.calibrate(sim, scene_opener("sim", world.plugins))
        for finger in FINGERS:
            source = sensor_dir("sim", sim.sensor_id(finger), finger, sim.calibration_root())
            target = sensor_dir("hardware", self.cameras[finger].url, finger, self.calibration_dir)
            made = [p for p in (target, *target.parents) if not p.exists()]
            target.mkdir(parents=True, exist_ok=True)
            self._linked += reversed(made)  # removed deepest first
            for file in sorted(source.iterdir()):
                link = target / file.name
                link.unlink(missing_ok=True)
                link.symlink_to(file.resolve())
                self._linked.append(link)

    def _unlink_sim_calibration(self) -> None:
        while self._linked:
            path = self._linked.pop()
            if path.is_symlink():
                path.unlink()
            elif path.is_dir() and not any(path.iterdir()):
                path.rmdir()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="trrg-emulate",
        description="Emulate a TRRG rig (servos, motor boards, UR5e, cameras) on this machine"
        " and write the hardware file that points at it.",
    )
    parser.add_argument("--host", default="127.0.0.10", help="loopback address of the arm")
    parser.add_argument("--out", default="emulated_hardware.yaml", help="hardware file to write")
    parser.add_argument(
        "--world",
        choices=WORLDS,
        default="kinematic",
        help="what moves behind the devices: simple kinematics, or a simulator scene paced"
        " to the wall clock with its tactile frames streamed (default: kinematic)",
    )
    parser.add_argument("--scene", help="the simulator's scene, with --world sim (default: empty)")
    parser.add_argument("--seed", type=int, help="the scene's seed, with --world sim (default: 0)")
    parser.add_argument(
        "--camera-rate-hz",
        type=float,
        help="the simulated cameras' frame rate, with --world sim (default: the scene's, 30):"
        " lower it on a machine whose tactile pipeline cannot take both cameras at 30",
    )
    args = parser.parse_args(argv)
    try:
        loopback = ipaddress.ip_address(args.host).is_loopback
    except ValueError:
        loopback = False
    if not loopback or ":" in args.host:
        return _usage(f"--host must be a loopback address (127.x.x.x), not {args.host!r}")
    sim_only = (args.scene, args.seed, args.camera_rate_hz)
    if args.world != "sim" and any(v is not None for v in sim_only):
        return _usage(
            "--scene, --seed and --camera-rate-hz set up the simulated world: add --world sim"
        )
    if args.camera_rate_hz is not None and not 0 < args.camera_rate_hz <= 120:
        return _usage(f"--camera-rate-hz must be in (0, 120], got {args.camera_rate_hz:g}")
    try:
        rig = EmulatedRig(
            args.host,
            world=args.world,
            scene=args.scene or "empty",
            seed=args.seed or 0,
            camera_rate_hz=args.camera_rate_hz,
        )
    except UsageError as error:
        return _usage(str(error))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    signal.signal(signal.SIGINT, signal.default_int_handler)  # also when started in background
    try:
        try:
            rig.start()
        except EmulatorError as error:  # e.g. the arm's ports are taken on that address
            return _usage(f"{error}: is another trrg-emulate running there? Try another --host")
        try:
            text = rig.hardware_yaml()
            Path(args.out).write_text(text)
            print(text, end="", flush=True)
            print(f"# written to {args.out}; Ctrl-C stops the rig", flush=True)
            _serve(rig, stop)
        finally:
            rig.stop()
    except KeyboardInterrupt:
        pass
    except RuntimeError as error:
        if rig.world_error is None:
            raise
        print(f"trrg-emulate: FAULT: {error}", file=sys.stderr)
        return 3
    return 0


def _serve(rig: EmulatedRig, stop: list) -> None:
    """Wait for Ctrl-C or SIGTERM; with the sim world, say when it falls behind real time,
    and end (its fault is raised by the rig's stop) if it fails."""
    world = rig.world
    last = world.rate() if world is not None else (0.0, 0.0)
    next_report_s = time.monotonic() + RATE_REPORT_S
    try:
        while not stop and rig.world_error is None:
            time.sleep(0.2)
            if world is not None and time.monotonic() >= next_report_s:
                now = world.rate()
                sim_s, wall_s = now[0] - last[0], now[1] - last[1]
                if wall_s > 0 and sim_s / wall_s < 0.95:
                    print(
                        f"# the simulated world runs at {sim_s / wall_s:.2f}x real time"
                        f" ({sim_s:.1f} s simulated in the last {wall_s:.1f} s): this machine"
                        " cannot keep up",
                        flush=True,
                    )
                last, next_report_s = now, next_report_s + RATE_REPORT_S
    except KeyboardInterrupt:
        pass
    if world is not None:
        sim_s, wall_s = world.rate()
        if wall_s > 0:
            print(
                f"# the simulated world held {sim_s / wall_s:.2f}x real time over {wall_s:.1f} s",
                flush=True,
            )


def _usage(message: str) -> int:
    print(f"trrg-emulate: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
