"""The calibration stages on the real hand, with a person doing what the simulator's
calibration scenes do: presenting and mounting the checkerboard, clearing the rollers,
placing the calibration ball and reading a force gauge. The fits and the files are the
simulator's (`procedures.py`, `stages.py`); only where the images and forces come from
differs.

- camera: live checkerboard detection while the person holds the board in varied poses
  (`board_views.py` decides which views are new and shows the image coverage), then the
  calibration tool at its two known mounting positions, asked for one by one;
- reference: the slow roll with nothing in contact, once the person says so;
- photometric: the ball pressed at places the tool names, the finger closing on it with
  known grip forces (the base servo's current through the linkage, as the driver reads
  it: no load cell), the press found in the image; then the ball on a force gauge, the
  arm pushing the pressed roller sideways, the person typing the gauge's readings.

While a stage drives the hand, its own thread reads and writes it every tick on the wall
clock, whatever the stage is doing (waiting for the person, fitting): the motor boards
stop their motors when commands stop coming.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from trrg_bt.hal.arm import Arm, ArmState, Pose
from trrg_bt.hal.backend import Backend
from trrg_bt.hal.camera import CameraFrame
from trrg_bt.hal.tick_loop import TICK_S
from trrg_bt.hand_model.calibration_board import TOOL_TURN_RAD, Checkerboard, tool_poses
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.sensors.calibration import board_views
from trrg_bt.sensors.calibration.board_views import GRID_CELLS, ViewCollector, coverage_map
from trrg_bt.sensors.calibration.camera import (
    CameraCalibration,
    calibrate_camera,
    find_board_corners,
)
from trrg_bt.sensors.calibration.procedures import (
    BALL_RADIUS_MM,
    SHEAR_PRESS_N,
    SHEAR_STEPS_M,
    SLOW_ROLL_RAD_S,
    SLOW_ROLL_TURNS,
    Press,
    ProcedureError,
    contact_shear_mm,
    fit_presses,
    press_circle,
    press_from_frames,
)
from trrg_bt.sensors.calibration.store import CalibrationError
from trrg_bt.sensors.forces import GelStiffness, fit_through_origin
from trrg_bt.sensors.parallax import ParallaxField
from trrg_bt.sensors.photometric.model import PhotometricModel
from trrg_bt.sensors.reference import ReferenceTable
from trrg_bt.sensors.roller_print import encoder_columns, gel_region
from trrg_bt.sensors.unwarp import Unwarper

# Where the ball is pressed, (along, around) mm of surface arc from the patch's middle,
# and with which grip forces at each place: the simulator's presses span +-16 mm along
# and +-6 mm around at 5-15 N.
PRESS_PLACES_MM = ((-12.0, -3.0), (0.0, -3.0), (12.0, -3.0), (-12.0, 3.0), (0.0, 3.0), (12.0, 3.0))
PLACE_FORCES_N = (5.0, 10.0, 15.0)
OPEN_GRIP_M = 0.020  # a pressing finger opens this far from the mid-plane to place the ball
OPEN_FORCE_N = 5.0
ROLL_STEP_RAD = SLOW_ROLL_RAD_S / 30.0  # between frames: the simulator's roll at 30 Hz, 1.9 deg
PRESS_SETTLE_S = 0.6  # the gel settles under the ball (the simulator's procedure waits as long)
SHEAR_SETTLE_S = 0.5
TOOL_VIEW_TIMEOUT_S = 5.0
FRAME_TIMEOUT_S = 2.0
MOVE_TIMEOUT_S = 10.0
_POLL_S = 0.005  # how often a wait looks at the hand and the cameras
NO_BOARD_HINT_S = 4.0  # say how a board must be shown after this long without one
LIKE_HINT_S = 3.0  # repeat "held like view k" at most this often
TOOL_POSITIONS = (
    "flat on the sensing patch at mid-length",
    f"turned {math.degrees(TOOL_TURN_RAD):.0f} deg about the rolling axis, towards +v",
)


class Person(Protocol):
    """Whoever is at the hand: told what happens, asked to do something and answer.

    `ask` returns the answer's line ("" for Enter alone) once the person has done what
    it says; it raises EOFError when no answer can come (input closed).
    """

    def say(self, text: str) -> None: ...

    def ask(self, text: str) -> str: ...


class _HandLoop:
    """The runner's read-write loop without a tree, on its own thread: every TICK_S of wall
    time the hand and the arm are read (which also kicks the arm's RTDE watchdog), the
    arm commands asked for are sent, the hand is written and the backend's faults are
    checked. The first fault is kept for the procedure to raise. Only this thread talks
    to the devices; the procedure reads `arm_state` and the hand's state, and sets the
    hand's command (one reference, replaced whole)."""

    def __init__(self, backend: Backend):
        self.backend = backend
        self.fault: BaseException | None = None
        self.arm_state: ArmState | None = None
        self._calls: queue.Queue[_ArmCall] = queue.Queue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        devices = self.backend.devices
        devices.hand.read()  # the first reading holds the hand where it is, before any command
        self.arm_state = devices.arm.read()
        devices.hand.write()
        self._thread = threading.Thread(target=self._run, name="calibration-hand", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def command_arm(self, command: Callable[[Arm], None]) -> None:
        """Have the loop's thread send `command(arm)` at its next tick; raises what the
        command raised, or the loop's fault."""
        call = _ArmCall(command)
        self._calls.put(call)
        while not call.done.wait(_POLL_S):
            if self.fault is not None:
                raise self.fault
        if call.error is not None:
            raise call.error

    def _run(self) -> None:
        devices = self.backend.devices
        next_s = time.monotonic()
        while not self._stop.is_set():
            try:
                devices.hand.read()
                self.arm_state = devices.arm.read()
                while not self._calls.empty():
                    self._calls.get().run(devices.arm)
                devices.hand.write()
                self.backend.check_faults()
            except BaseException as error:  # raised by the procedure at its next wait
                self.fault = error
                return
            next_s += TICK_S
            slack = next_s - time.monotonic()
            if slack > 0:
                self._stop.wait(slack)
            else:
                next_s = time.monotonic()


@dataclass
class _ArmCall:
    command: Callable[[Arm], None]
    done: threading.Event = field(default_factory=threading.Event)
    error: BaseException | None = None

    def run(self, arm: Arm) -> None:
        try:
            self.command(arm)
        except Exception as error:  # the procedure's to raise
            self.error = error
        finally:
            self.done.set()


class GuidedProcedures:
    """The calibration stages (`stages.Procedures`) on a real-time backend, with `person`
    presenting, mounting and placing what the simulator's scenes show.

    `start(hand=...)` starts the backend: only its cameras (all the camera stage needs:
    the camera and its mirror on the bench) or everything, with the hand loop; `stop()`
    ends the loop (the caller then makes the safe stop and closes the backend).
    """

    def __init__(
        self,
        backend: Backend,
        person: Person,
        *,
        fingers: Sequence[str] = FINGERS,
        board: Checkerboard | None = None,
        min_free_views: int = board_views.MIN_FREE_VIEWS,
        press_places_mm: Sequence[tuple[float, float]] = PRESS_PLACES_MM,
        place_forces_n: Sequence[float] = PLACE_FORCES_N,
        slow_roll_rad_s: float = SLOW_ROLL_RAD_S,
    ):
        if not press_places_mm or not place_forces_n:
            raise ValueError("the photometric stage needs at least one press place and force")
        if len(press_places_mm) * len(place_forces_n) < 2:
            raise ValueError("fitting the normal stiffness needs at least two presses")
        if not backend.realtime:
            raise ValueError(
                f"backend '{backend.name}' is simulated: its calibration scenes calibrate it"
            )
        self.backend = backend
        self.person = person
        self.hand_live = False
        self.fingers = tuple(fingers)
        self.board = board or Checkerboard()
        self.min_free_views = min_free_views
        self.press_places_mm = tuple(press_places_mm)
        self.place_forces_n = tuple(place_forces_n)
        self.slow_roll_rad_s = slow_roll_rad_s
        self.geometry = RollerGeometry()
        self._loop = _HandLoop(backend)
        self._cameras_done = False

    def start(self, hand: bool = True) -> None:
        """Start the backend's cameras, and with `hand` everything (StartupError if a
        device fails its check); the hand loop then runs until `stop()`."""
        if hand:
            self.backend.start()
            self.hand_live = True  # from here on a failure ends in the caller's safe stop
            self._loop.start()
        else:
            self.backend.start_cameras()

    def stop(self) -> None:
        self._loop.stop()

    # --- waiting, the hand looked after -------------------------------------------------
    def _check(self) -> None:
        if self._loop.fault is not None:
            raise self._loop.fault
        if not self.hand_live:
            self.backend.check_faults()

    def _wait(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Poll `done()` until it holds (True) or for `timeout_s` of wall time (False)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._check()
            if done():
                return True
            if time.monotonic() > deadline:
                return False
            time.sleep(_POLL_S)

    def _pause(self, duration_s: float) -> None:
        self._wait(lambda: False, duration_s)

    # --- what the person is told and asked ----------------------------------------------
    def _say(self, text: str) -> None:
        self.person.say(text)

    def _ask(self, text: str) -> str:
        self._check()
        try:
            answer = self.person.ask(text)
        except EOFError:
            raise ProcedureError(f"no answer (the input was closed) to: {text}") from None
        self._check()
        return answer

    def _ask_newtons(self, text: str) -> float:
        while True:
            answer = self._ask(text).strip().removesuffix("N").strip()
            try:
                value = float(answer)
            except ValueError:
                self._say(f"'{answer}' is not a number of newtons: type it as 1.5, say")
                continue
            if math.isfinite(value):
                return value
            self._say(f"'{answer}' is not a force")

    def _hand_ready(self, stage: str) -> None:
        if not self.hand_live:
            raise ProcedureError(
                f"the {stage} stage drives the hand: start the whole backend, not only its cameras"
            )

    # --- frames -----------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.backend.devices.clock.now_s()

    def _frame_after(self, finger: str, after_s: float) -> CameraFrame:
        """The first frame of `finger`'s camera captured after `after_s` (backend clock)."""
        camera = self.backend.devices.cameras[finger]

        def arrived() -> bool:
            frame = camera.latest()
            return frame is not None and frame.capture_time_s > after_s

        if not self._wait(arrived, FRAME_TIMEOUT_S):
            raise ProcedureError(f"camera {finger} delivered no new frame in {FRAME_TIMEOUT_S:g} s")
        return camera.latest()

    # --- camera -------------------------------------------------------------------------
    def cameras(self) -> dict[str, CameraCalibration]:
        """Each camera from free views the person presents and the tool's two positions."""
        result = {}
        for finger in self.fingers:
            free = self._free_views(finger)
            tool = [self._tool_view(finger, k) for k in range(len(TOOL_POSITIONS))]
            self._say(f"camera {finger}: fitting the camera to {len(free)} + {len(tool)} views")
            try:
                result[finger] = calibrate_camera(
                    free, tool, self.board, tool_poses(self.board), skip_undetected=True
                )
            except CalibrationError as error:
                raise ProcedureError(f"camera {finger}: {error}") from None
        self._cameras_done = True
        return result

    def _free_views(self, finger: str) -> list[np.ndarray]:
        first = self._frame_after(finger, self._now_s())
        height, width = first.image.shape[:2]
        views = ViewCollector((width, height), self.board, min_views=self.min_free_views)
        cols, rows = self.board.pattern_size
        self._say(
            f"camera {finger}: hold the {rows} x {cols} checkerboard over the sensing patch,"
            " all of it in view, and show it in many poses: tilted, along and around the"
            " roller, nearer and farther. A view is taken when the board is held still in a"
            f" pose unlike the ones taken; at least {views.min_views} views, with corners in"
            f" {views.cells_wanted} of the {GRID_CELLS * GRID_CELLS} parts of the image if"
            " the patch reaches them."
        )
        frame = first
        board_seen_s = like_said_s = self._now_s()
        like_said: int | None = None
        while not views.enough:
            try:
                corners = find_board_corners(frame.image, self.board)
            except CalibrationError:
                views.lost()
                if self._now_s() - board_seen_s > NO_BOARD_HINT_S:
                    self._say(
                        f"camera {finger}: no whole board seen for {NO_BOARD_HINT_S:g} s: all"
                        " its corners must be in the image, sharp and evenly lit"
                    )
                    board_seen_s = self._now_s()
            else:
                board_seen_s = self._now_s()
                offer = views.offer(frame.image, corners)
                if offer.outcome == "taken":
                    self._say(
                        f"camera {finger}: view {offer.view + 1} taken ({len(views.images)}"
                        f" of at least {views.min_views}); corners seen in"
                        f" {int(views.cells.sum())} of {GRID_CELLS * GRID_CELLS} parts of"
                        f" the image:\n{coverage_map(views.cells)}"
                    )
                elif offer.outcome == "like" and (
                    offer.view != like_said or self._now_s() - like_said_s > LIKE_HINT_S
                ):
                    self._say(
                        f"camera {finger}: the board is held like view {offer.view + 1}:"
                        " tilt or move it further"
                    )
                    like_said, like_said_s = offer.view, self._now_s()
            frame = self._frame_after(finger, frame.capture_time_s)
        return views.images

    def _tool_view(self, finger: str, position: int) -> np.ndarray:
        while True:
            self._ask(
                f"camera {finger}: mount the calibration tool on the stator at position"
                f" {position + 1} ({TOOL_POSITIONS[position]}), then press Enter"
            )
            image = self._still_board(finger, self._now_s(), TOOL_VIEW_TIMEOUT_S)
            if image is not None:
                self._say(f"camera {finger}: tool position {position + 1} taken")
                return image
            self._say(
                f"camera {finger}: no still, whole checkerboard seen in"
                f" {TOOL_VIEW_TIMEOUT_S:g} s at tool position {position + 1}: check that the"
                " tool sits in its mounting and the board is lit"
            )

    def _still_board(self, finger: str, after_s: float, timeout_s: float) -> np.ndarray | None:
        """The first frame after `after_s` showing the board where the frame before did."""
        deadline_s = after_s + timeout_s
        previous = None
        while self._now_s() < deadline_s:
            frame = self._frame_after(finger, after_s)
            after_s = frame.capture_time_s
            try:
                corners = find_board_corners(frame.image, self.board)
            except CalibrationError:
                previous = None
                continue
            outline = board_views.board_outline(corners, self.board)
            if previous is not None and (
                board_views.outline_motion_px(outline, previous) < board_views.STILL_PX
            ):
                return frame.image
            previous = outline
        return None

    def _frame_period_s(self, finger: str, frames: int = 10) -> float:
        """The camera's frame period (s), over a few frames' captures."""
        stamps = [self._frame_after(finger, self._now_s()).capture_time_s]
        while len(stamps) < frames:
            stamps.append(self._frame_after(finger, stamps[-1]).capture_time_s)
        return (stamps[-1] - stamps[0]) / (len(stamps) - 1)

    # --- reference ----------------------------------------------------------------------
    def references(
        self, unwarpers: dict[str, Unwarper], px_per_mm: float
    ) -> dict[str, ReferenceTable]:
        """Both rollers turned slowly with nothing in contact, every frame a reference; as
        slowly as the slower camera needs (ROLL_STEP_RAD between frames), and once more at
        half the speed if frames were lost on the way (the table needs them all)."""
        self._hand_ready("reference")
        if self._cameras_done:
            self._ask(
                "the cameras are calibrated: put the rollers back on their stators, then"
                " press Enter"
            )
        fingers = [f for f in self.fingers if f in unwarpers]
        period_s = max(self._frame_period_s(f) for f in fingers)
        speed_rad_s = min(self.slow_roll_rad_s, ROLL_STEP_RAD / period_s)
        turn_rad = SLOW_ROLL_TURNS * 2 * math.pi
        self._ask(
            f"reference frames: both rollers will turn {SLOW_ROLL_TURNS:g} times, slowly"
            f" (about {turn_rad / speed_rad_s:.0f} s). Make sure nothing touches either"
            " roller, then press Enter"
        )
        tables: dict[str, ReferenceTable] = {}
        for attempt in range(2):
            frames = self._roll(fingers, unwarpers, speed_rad_s, turn_rad)
            for finger in [f for f in fingers if f not in tables]:
                try:
                    tables[finger] = ReferenceTable.build(
                        frames[finger], encoder_columns(px_per_mm)
                    )
                except ValueError as error:
                    if attempt == 1:
                        raise ProcedureError(f"finger {finger}'s reference roll: {error}") from None
                    self._say(f"finger {finger}'s reference roll: {error}")
            if len(tables) == len(fingers):
                break
            speed_rad_s /= 2
            self._say(
                f"rolling again at half the speed (about {turn_rad / speed_rad_s:.0f} s);"
                " nothing may touch the rollers"
            )
        self._check()  # the hand was looked after while the tables were built
        return tables

    def _roll(
        self,
        fingers: list[str],
        unwarpers: dict[str, Unwarper],
        speed_rad_s: float,
        turn_rad: float,
    ) -> dict[str, list[np.ndarray]]:
        """Every frame, unwarped, while the rollers turn `turn_rad` at `speed_rad_s`."""
        hand = self.backend.devices.hand
        for finger in fingers:
            hand.finger(finger).command_roller_velocity(speed_rad_s)
        frames: dict[str, list[np.ndarray]] = {f: [] for f in fingers}
        try:
            self._pause(0.3)  # up to speed
            start = {f: hand.state.fingers[f].roller_angle_rad for f in fingers}
            last = {f: -1 for f in fingers}

            def turned() -> bool:
                for finger in fingers:
                    frame = self.backend.devices.cameras[finger].latest()
                    if frame is not None and frame.sequence > last[finger]:
                        last[finger] = frame.sequence
                        frames[finger].append(unwarpers[finger](frame.image))
                angles = hand.state.fingers
                return all(abs(angles[f].roller_angle_rad - start[f]) >= turn_rad for f in fingers)

            timeout_s = 2.0 * turn_rad / speed_rad_s + 2.0
            if not self._wait(turned, timeout_s):
                done = {f: abs(hand.state.fingers[f].roller_angle_rad - start[f]) for f in fingers}
                raise ProcedureError(
                    "the rollers did not turn as commanded: "
                    + ", ".join(f"{f} {done[f] / turn_rad:.2f}" for f in fingers)
                    + f" of {SLOW_ROLL_TURNS:g} turns in {timeout_s:.0f} s"
                )
        finally:
            for finger in fingers:
                hand.finger(finger).command_roller_velocity(0.0)
        self._pause(0.3)
        return frames

    # --- photometric and forces ---------------------------------------------------------
    def photometric(
        self,
        unwarpers: dict[str, Unwarper],
        tables: dict[str, ReferenceTable],
        px_per_mm: float,
    ) -> dict[str, tuple[PhotometricModel, GelStiffness]]:
        """Ball presses at the named places -> model and normal stiffness; the ball on a
        force gauge, the roller pushed sideways -> shear stiffness."""
        self._hand_ready("photometric")
        result = {}
        for finger in [f for f in self.fingers if f in unwarpers]:
            unwarper, table = unwarpers[finger], tables[finger]
            presses: list[Press] = []
            for k, place_mm in enumerate(self.press_places_mm):
                presses += self._presses_at(finger, k, place_mm, unwarper, table)
            try:
                model, normal = fit_presses(presses, px_per_mm, finger)
            except ValueError as error:
                raise ProcedureError(f"finger {finger}'s ball presses: {error}") from None
            shear = self._shear_stiffness(finger, unwarper, table, model)
            result[finger] = (model, GelStiffness(normal, shear))
        self._check()
        return result

    def _place_words(self, along_mm: float, around_mm: float) -> str:
        u = along_mm / (self.geometry.r0_m * 1000)
        v = around_mm / (self.geometry.mid_radius_m * 1000)
        along = "away from" if along_mm >= 0 else "towards"
        around = "+v" if around_mm >= 0 else "-v"
        return (
            f"u = {u:+.3f} rad, v = {v:+.3f} rad, i.e. {abs(along_mm):g} mm along the roller"
            f" from its middle ({along} the encoder band's end) and {abs(around_mm):g} mm"
            f" around it (towards {around}: where the surface goes when the roller turns"
            f" {'backwards' if around_mm >= 0 else 'forwards'})"
        )

    def _presses_at(
        self,
        finger: str,
        index: int,
        place_mm: tuple[float, float],
        unwarper: Unwarper,
        table: ReferenceTable,
    ) -> list[Press]:
        """The ball pressed at one place with each of `place_forces_n`, until it shows."""
        along_mm, around_mm = place_mm
        while True:
            self._open(finger)
            self._ask(
                f"ball press {index + 1} of {len(self.press_places_mm)} on roller {finger}:"
                f" put the calibration ball ({BALL_RADIUS_MM:g} mm radius) on its stand at"
                f" {self._place_words(along_mm, around_mm)}. Finger {finger} will close on it"
                f" with up to {max(self.place_forces_n):g} N; press Enter when it is in place"
            )
            untouched = self._frame_after(finger, self._now_s())
            presses = []
            for force_n in self.place_forces_n:
                pressed = self._close_on_ball(finger, force_n)
                if pressed is None:
                    break
                frame, measured_n = pressed
                presses.append(
                    press_from_frames(unwarper, table, untouched.image, frame.image, measured_n)
                )
            self._open(finger)
            if len(presses) < len(self.place_forces_n):
                continue
            try:
                centre_px, _ = press_circle(presses[0], unwarper.px_per_mm)
            except ProcedureError as error:
                self._say(f"roller {finger}: {error}: is the ball on the sensing patch?")
                continue
            found_along, found_around = unwarper.pixel_to_mm(*centre_px)
            forces = ", ".join(f"{p.normal_n:.1f}" for p in presses)
            self._say(
                f"roller {finger}: pressed at {found_along:+.1f} mm along, {found_around:+.1f}"
                f" mm around (asked {along_mm:+g}, {around_mm:+g}) with {forces} N"
            )
            return presses

    def _close_on_ball(self, finger: str, force_n: float) -> tuple[CameraFrame, float] | None:
        """Close `finger` on the ball with `force_n`; once it pushes steadily, the frame
        and the grip force measured (the mean over the settling). None if the finger
        closed without meeting the ball."""
        hand = self.backend.devices.hand
        hand.finger(finger).command_grip(0.0, force_n)
        stamps: list[float] = []
        positions: list[float] = []

        def pushing() -> bool:
            state = hand.state
            if stamps and state.stamp_s == stamps[-1]:
                return False  # no new reading yet
            stamps.append(state.stamp_s)
            finger_state = state.fingers[finger]
            positions.append(finger_state.grip_position_m)
            back = next((k for k in range(len(stamps)) if stamps[-1] - stamps[k] <= 0.1), 0)
            steady = stamps[-1] - stamps[0] > 0.1 and abs(positions[-1] - positions[back]) < 5e-5
            met = finger_state.grip_force_n > 0.7 * force_n
            return steady and (met or finger_state.grip_position_m < 5e-4)

        if not self._wait(pushing, MOVE_TIMEOUT_S):
            raise ProcedureError(
                f"finger {finger} did not come to rest on the ball in {MOVE_TIMEOUT_S:g} s"
            )
        if hand.state.fingers[finger].grip_force_n <= 0.7 * force_n:
            self._say(
                f"finger {finger} closed to {hand.state.fingers[finger].grip_position_m * 1000:.1f}"
                " mm without meeting the ball: put it back where asked"
            )
            return None
        settled: dict[float, float] = {}  # the grip force of each reading, by its stamp
        settle_end_s = time.monotonic() + PRESS_SETTLE_S

        def settled_for_good() -> bool:
            state = hand.state
            settled[state.stamp_s] = state.fingers[finger].grip_force_n
            return time.monotonic() >= settle_end_s

        self._wait(settled_for_good, 2 * PRESS_SETTLE_S)
        frame = self._frame_after(finger, self._now_s())
        forces_n = list(settled.values())
        return frame, float(np.mean(forces_n[len(forces_n) // 2 :]))

    def _open(self, finger: str) -> None:
        hand = self.backend.devices.hand
        hand.finger(finger).command_grip(OPEN_GRIP_M, OPEN_FORCE_N)
        if not self._wait(
            lambda: hand.state.fingers[finger].grip_position_m > OPEN_GRIP_M - 0.001,
            MOVE_TIMEOUT_S,
        ):
            raise ProcedureError(
                f"finger {finger} did not open to {OPEN_GRIP_M * 1000:g} mm in {MOVE_TIMEOUT_S:g} s"
            )

    def _shear_stiffness(
        self, finger: str, unwarper: Unwarper, table: ReferenceTable, model: PhotometricModel
    ) -> float:
        """The simulator's shear procedure with a force gauge for its load cell: the ball on
        the gauge's tip pressed with SHEAR_PRESS_N, the arm pushing the hand along the
        roller in steps, the mean marker shift in the contact fitted to the readings."""
        steps = ", ".join(f"{step * 1000:+g}" for step in SHEAR_STEPS_M)
        while True:
            self._open(finger)
            self._ask(
                f"shear on roller {finger}: hold the calibration ball on the force gauge's tip,"
                " the gauge fixed with its axis along the roller and the ball at the middle of"
                f" the sensing patch. Finger {finger} will close on it with"
                f" {SHEAR_PRESS_N:g} N and the arm move the hand along the roller by {steps}"
                " mm; press Enter when it is in place"
            )
            if self._close_on_ball(finger, SHEAR_PRESS_N) is not None:
                break
        parallax = ParallaxField(unwarper)
        region = gel_region(unwarper.visible_mask, unwarper.px_per_mm)
        start = self._loop.arm_state.tcp_pose
        axis = rotation_matrix(start.rotation_rad)[:, 1]  # tool y: along the rollers
        shear_mm, force_n = [], []
        for step_m in SHEAR_STEPS_M:
            target = np.asarray(start.position_m) + step_m * axis
            self._move_arm(Pose(tuple(target), start.rotation_rad))
            self._pause(SHEAR_SETTLE_S)
            reading_n = self._ask_newtons(
                f"roller {finger} pushed {step_m * 1000:+g} mm along itself: type the force"
                " gauge's reading in N, then press Enter"
            )
            frame = self._frame_after(finger, self._now_s())
            shear_mm.append(contact_shear_mm(frame.image, unwarper, table, parallax, region, model))
            force_n.append(abs(reading_n))
        self._move_arm(start)
        self._open(finger)
        try:
            return fit_through_origin(np.array(shear_mm), np.array(force_n), "shear stiffness")
        except ValueError as error:
            raise ProcedureError(f"finger {finger}: {error}") from None

    def _move_arm(self, pose: Pose) -> None:
        self._loop.command_arm(lambda arm: arm.move_linear(pose, 0.01, 0.5))
        self._pause(0.1)
        if not self._wait(lambda: not self._loop.arm_state.moving, MOVE_TIMEOUT_S):
            raise ProcedureError(f"the arm did not reach its push in {MOVE_TIMEOUT_S:g} s")
