"""The tactile calibration procedures, run against a backend through the HAL.

Each procedure opens the calibration scene it needs, drives the hand as the paper's
procedure does and fits from the camera images (plus, for the forces, the rig's reference
load cell), per finger:

- camera: the calibration tool's checkerboard, at its two known mounting positions and
  in free poses -> intrinsics, distortion, the camera's pose in the stator frame;
- reference: the roller turning slowly with nothing in contact -> the reference table;
- photometric: a ball of known radius pressed at several forces -> the colour-to-gradient
  model and the gel's normal stiffness; the pressed roller then pushed sideways -> its
  shear stiffness.

The scenes come from the `OpenScene` callable the caller passes (`trrg_bt.runtime.launch`
builds it from the backend plugins), so nothing here knows how backends are made. The
fits from the frames (`press_from_frames`, `fit_presses`, `contact_shear_mm`) are also the
real hand's (`guided.py`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from trrg_bt.hal.arm import Pose
from trrg_bt.hal.backend import Backend
from trrg_bt.hal.camera import CameraFrame
from trrg_bt.hal.sensor import OpenScene
from trrg_bt.hal.tick_loop import TICK_S, tick
from trrg_bt.hand_model.calibration_board import Checkerboard, tool_poses
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import rotation_matrix
from trrg_bt.sensors import markers
from trrg_bt.sensors.calibration.camera import CameraCalibration, calibrate_camera
from trrg_bt.sensors.contact import contact_features
from trrg_bt.sensors.forces import GelStiffness, fit_through_origin
from trrg_bt.sensors.parallax import ParallaxField
from trrg_bt.sensors.photometric.fitting import calibrate as calibrate_photometric_model
from trrg_bt.sensors.photometric.marker_fill import marker_mask
from trrg_bt.sensors.photometric.model import PhotometricModel
from trrg_bt.sensors.pipeline import SHEAR_CORE_RADIUS_MM, TRACK_THRESHOLD_PER_PITCH
from trrg_bt.sensors.reference import ReferenceTable, measure_marker_geometry
from trrg_bt.sensors.roller_print import encoder_columns, gel_region
from trrg_bt.sensors.shear import shear_features
from trrg_bt.sensors.unwarp import Unwarper

CHECKERBOARD_VIEWS = 20  # the calibration scene's views: the tool's two positions, then free
TOOL_VIEWS = 2
SLOW_ROLL_RAD_S = 1.0  # ~1.9 deg between frames at 30 Hz
SLOW_ROLL_TURNS = 1.15
BALL_RADIUS_MM = 4.0  # the calibration ball (a published fact of the rig)
# Presses 0.3-1 mm deep at the gel's ~15 N/mm, each at its own place on the patch (the
# scene's seed). In shallower ones the gel's spread rounds the rim that the ball's cap
# labels (at 2 N the cap's slopes are twice the gel's), and the model learned to over-read.
# Deeper ones (18 and 22 N added, in a trial with presses over +-18 x +-10 mm) read
# 1.2-1.5 mm presses nearer their depth (gain 0.87 against 0.82) but every press worse in
# shape (depth RMSE 262 against 193 um).
PRESS_FORCES_N = (5.0, 6.5, 8.0, 10.0, 12.0, 15.0)
PRESSES_PER_FORCE = 3
# A press whose load cell reads less than this share of the commanded force did not press
# the ball home (the ball out of the finger's reach: on the simulator, before its scene
# moved the ball out where the barrel narrows, 3 of 24 places far along and high read
# ~0 N): its image would teach the model slopes the frame does not show, so another place
# is pressed instead.
MIN_PRESS_FORCE_SHARE = 0.5
MAX_PRESS_ATTEMPTS_PER_PRESS = 4  # seeds tried for one press before the procedure gives up
SHEAR_STEPS_M = (0.0003, 0.0006, -0.0003, -0.0006)  # sideways pushes of the pressed roller
SHEAR_PRESS_N = 4.0
# The change in shading falls off towards the contact's rim: the half-level contour of the
# blurred difference lies inside the true contact circle by about this factor.
CONTACT_RADIUS_PER_HALF_LEVEL = 1.0


class ProcedureError(RuntimeError):
    """A calibration procedure could not get what it needs from the scene."""


@dataclass
class LoadCellReading:
    """What the rig's reference load cell read at a frame's capture: N, on the roller,
    normal and tangential (along u, along v)."""

    normal_n: float
    tangential_n: tuple[float, float]


# --- driving the backend ------------------------------------------------------------------
def next_frames(backend: Backend, fingers, after: dict[str, int], timeout_s: float = 1.0):
    """Tick until each finger's camera has a frame newer than `after[finger]`."""
    frames: dict[str, CameraFrame] = {}
    for _ in range(round(timeout_s / TICK_S)):
        for finger in fingers:
            frame = backend.devices.cameras[finger].latest()
            if frame is not None and frame.sequence > after.get(finger, -1):
                frames[finger] = frame
        if len(frames) == len(fingers):
            return frames
        tick(backend, TICK_S)
    missing = sorted(set(fingers) - set(frames))
    raise ProcedureError(f"camera {', '.join(missing)} delivered no new frame in {timeout_s} s")


def settled_frame(backend: Backend, finger: str, settle_s: float) -> CameraFrame:
    """The first frame captured after `settle_s` more of simulated/real time."""
    tick(backend, settle_s)
    latest = backend.devices.cameras[finger].latest()
    after = {finger: latest.sequence if latest is not None else -1}
    return next_frames(backend, [finger], after)[finger]


def read_load_cell(backend: Backend, finger: str, sequence: int) -> LoadCellReading:
    """The rig's reference force at frame `sequence`; backends without one cannot run the
    force calibration."""
    load_cell = getattr(backend, "load_cell", None)
    if load_cell is None:
        raise ProcedureError(
            f"backend '{backend.name}' has no reference load cell for the force calibration"
        )
    normal_n, tangential_n = load_cell(finger, sequence)
    return LoadCellReading(float(normal_n), (float(tangential_n[0]), float(tangential_n[1])))


# --- camera -------------------------------------------------------------------------------
def calibrate_cameras(open_scene: OpenScene, fingers=FINGERS) -> dict[str, CameraCalibration]:
    """Collect one round of the checkerboard scene's views per camera and calibrate."""
    backend = open_scene("calib_checkerboard", 0)
    try:
        backend.use_tactile_cameras()
        views: dict[str, dict[int, np.ndarray]] = {f: {} for f in fingers}
        last = {f: -1 for f in fingers}
        while any(len(v) < CHECKERBOARD_VIEWS for v in views.values()):
            frames = next_frames(backend, fingers, last)
            for finger, frame in frames.items():
                last[finger] = frame.sequence
                views[finger].setdefault(frame.sequence % CHECKERBOARD_VIEWS, frame.image)
    finally:
        backend.close()
    board = Checkerboard()
    result = {}
    for finger in fingers:
        ordered = [views[finger][k] for k in range(CHECKERBOARD_VIEWS)]
        result[finger] = calibrate_camera(
            ordered[TOOL_VIEWS:],
            ordered[:TOOL_VIEWS],
            board,
            tool_poses(board),
            skip_undetected=True,
        )
    return result


# --- reference ----------------------------------------------------------------------------
def calibrate_references(
    open_scene: OpenScene, unwarpers: dict[str, Unwarper], px_per_mm: float
) -> dict[str, ReferenceTable]:
    """Turn both rollers slowly with nothing in contact; every frame is a reference."""
    fingers = list(unwarpers)
    backend = open_scene("calib_slow_roll", 0)
    try:
        backend.use_tactile_cameras()
        hand = backend.devices.hand
        hand.read()
        for finger in fingers:
            hand.finger(finger).command_roller_velocity(SLOW_ROLL_RAD_S)
        tick(backend, 0.3)  # up to speed
        duration_s = SLOW_ROLL_TURNS * 2 * math.pi / SLOW_ROLL_RAD_S
        frames: dict[str, list[np.ndarray]] = {f: [] for f in fingers}
        last = {f: -1 for f in fingers}
        for _ in range(round(duration_s * 30.0 * 1.5)):
            got = next_frames(backend, fingers, last)
            for finger, frame in got.items():
                if frame.sequence > last[finger]:
                    last[finger] = frame.sequence
                    frames[finger].append(unwarpers[finger](frame.image))
            if min(len(v) for v in frames.values()) >= duration_s * 30.0:
                break
        for finger in fingers:
            hand.finger(finger).command_roller_velocity(0.0)
    finally:
        backend.close()
    return {f: ReferenceTable.build(frames[f], encoder_columns(px_per_mm)) for f in fingers}


# --- photometric and forces -----------------------------------------------------------------
@dataclass
class Press:
    """One ball press as the fit takes it: the unwarped frame (gel only, the rest from the
    background), the no-contact reference it is compared with, where the image shows gel,
    and the normal force the ball was pressed with (N)."""

    unwarped: np.ndarray
    background: np.ndarray
    region: np.ndarray  # where the image shows gel (roller_print.gel_region)
    normal_n: float


def press_from_frames(
    unwarper: Unwarper,
    table: ReferenceTable,
    untouched_image: np.ndarray,
    pressed_image: np.ndarray,
    normal_n: float,
) -> Press:
    """A `Press` from the raw frames just before and during a press: the background is
    the reference that the untouched frame matches (the roller has not turned since)."""
    unwarped = unwarper(pressed_image)
    background = table.background(table.lookup(unwarper(untouched_image)))
    region = gel_region(unwarper.visible_mask, unwarper.px_per_mm)
    unwarped = np.where(region[..., None], unwarped, background)
    return Press(unwarped, background, region, float(normal_n))


def fit_presses(
    presses: list[Press], px_per_mm: float, finger: str
) -> tuple[PhotometricModel, float]:
    """The colour-to-gradient model learnt from the presses' contact circles (found in the
    images), and the normal stiffness (N per mm of peak depth) it then reads in them.

    Raises:
        ProcedureError: a press shows no contact.
    """
    circles = []
    for k, press in enumerate(presses):
        try:
            circles.append(press_circle(press, px_per_mm))
        except ProcedureError as error:
            raise ProcedureError(f"finger {finger}, press {k}: {error}") from None
    centers, radii = zip(*circles, strict=True)
    model = calibrate_photometric_model(
        presses[0].background,
        [p.unwarped for p in presses],
        list(centers),
        list(radii),
        BALL_RADIUS_MM,
        1.0 / px_per_mm,
    )
    peaks = [float(model.depth(p.unwarped, p.background).max()) for p in presses]
    normal = fit_through_origin(
        np.array(peaks), np.array([p.normal_n for p in presses]), "normal stiffness"
    )
    return model, normal


def calibrate_photometric(
    open_scene: OpenScene,
    unwarpers: dict[str, Unwarper],
    references: dict[str, ReferenceTable],
    px_per_mm: float,
) -> dict[str, tuple[PhotometricModel, GelStiffness]]:
    """Ball presses -> colour-to-gradient model and normal stiffness; pushes -> shear."""
    result = {}
    for finger in unwarpers:
        presses = _pressed_home(open_scene, finger, unwarpers, references)
        model, normal = fit_presses(presses, px_per_mm, finger)
        shear = _shear_stiffness(open_scene, finger, unwarpers, references, model, px_per_mm)
        result[finger] = (model, GelStiffness(normal, shear))
    return result


def _pressed_home(open_scene, finger, unwarpers, references) -> list[Press]:
    """`PRESSES_PER_FORCE` presses at each of `PRESS_FORCES_N`, each scene seed a new place;
    a press the load cell read under `MIN_PRESS_FORCE_SHARE` of its force is left out and
    the next seed pressed instead.

    Raises:
        ProcedureError: `MAX_PRESS_ATTEMPTS_PER_PRESS` presses in a row left out (the ball
            is not where the scene puts it).
    """
    presses: list[Press] = []
    wanted = [f for f in PRESS_FORCES_N for _ in range(PRESSES_PER_FORCE)]
    seed = 0
    for force_n in wanted:
        for _ in range(MAX_PRESS_ATTEMPTS_PER_PRESS):
            press = _press(open_scene, seed, finger, force_n, unwarpers, references)
            seed += 1
            if press.normal_n >= MIN_PRESS_FORCE_SHARE * force_n:
                presses.append(press)
                break
        else:
            raise ProcedureError(
                f"finger {finger}: {MAX_PRESS_ATTEMPTS_PER_PRESS} presses in a row at"
                f" {force_n:g} N read under {MIN_PRESS_FORCE_SHARE:.0%} of it on the load"
                " cell: is the calibration ball in place?"
            )
    return presses


def _hand_facing_ball(backend: Backend, finger: str) -> None:
    """The calibration scene presses the ball with A; for B turn the hand about tool z."""
    if finger == "A":
        return
    arm = backend.devices.arm
    arm.read()
    arm.rotate_wrist(math.pi, 1.5)
    for _ in range(round(10.0 / TICK_S)):
        tick(backend, TICK_S)
        if not arm.read().moving:
            return
    raise ProcedureError("the wrist did not turn the hand to the calibration ball")


def _press(open_scene, seed, finger, force_n, unwarpers, references) -> Press:
    backend = open_scene("calib_ball_press", seed)
    try:
        backend.use_tactile_cameras()
        _hand_facing_ball(backend, finger)
        untouched = settled_frame(backend, finger, 0.05)
        hand = backend.devices.hand
        hand.read()
        hand.finger(finger).command_grip(0.0, force_n)
        frame = settled_frame(backend, finger, 0.6)
        reading = read_load_cell(backend, finger, frame.sequence)
    finally:
        backend.close()
    return press_from_frames(
        unwarpers[finger], references[finger], untouched.image, frame.image, reading.normal_n
    )


def press_circle(press: Press, px_per_mm: float) -> tuple[tuple[float, float], float]:
    """The contact circle of a press, from the difference image with the markers left out
    (they shift under load and would dominate it): the centroid of the region that
    changed, and the radius of a circle of its area."""
    markers = marker_mask(press.unwarped) | marker_mask(press.background)
    diff = np.abs(press.unwarped.astype(np.float32) - press.background.astype(np.float32))
    diff = diff.sum(axis=2)
    diff[markers] = 0.0
    sigma = 0.25 * px_per_mm
    weight = cv2.GaussianBlur((~markers).astype(np.float32), (0, 0), sigma)
    diff = cv2.GaussianBlur(diff, (0, 0), sigma) / np.maximum(weight, 0.05)
    diff[~press.region] = 0.0
    peak = float(diff.max())
    floor = float(np.median(diff))
    if peak < floor + 10.0:
        raise ProcedureError(
            f"a ball press left no visible contact in the image (peak {peak:.1f} DN over a"
            f" floor of {floor:.1f})"
        )
    region = (diff > floor + 0.5 * (peak - floor)).astype(np.uint8)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(region)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area = float(stats[largest, cv2.CC_STAT_AREA])
    center = (float(centroids[largest][0]), float(centroids[largest][1]))
    return center, math.sqrt(area / math.pi) * CONTACT_RADIUS_PER_HALF_LEVEL


def _shear_stiffness(open_scene, finger, unwarpers, references, model, px_per_mm) -> float:
    """Press the ball at SHEAR_PRESS_N, push the hand sideways along the roller in steps;
    fit the mean marker displacement in the contact, less its parallax (as the pipeline
    measures it), against the load cell's tangential force."""
    backend = open_scene("calib_ball_press", 100)
    shear_mm, force_n = [], []
    try:
        backend.use_tactile_cameras()
        _hand_facing_ball(backend, finger)
        hand, arm = backend.devices.hand, backend.devices.arm
        hand.read()
        hand.finger(finger).command_grip(0.0, SHEAR_PRESS_N)
        tick(backend, 0.6)
        table = references[finger]
        unwarper = unwarpers[finger]
        parallax = ParallaxField(unwarper)
        region = gel_region(unwarper.visible_mask, px_per_mm)
        start = arm.read().tcp_pose
        axis = rotation_matrix(start.rotation_rad)[:, 1]  # tool y: along the rollers
        for step_m in SHEAR_STEPS_M:
            target = np.asarray(start.position_m) + step_m * axis
            arm.move_linear(Pose(tuple(target), start.rotation_rad), 0.01, 0.5)
            frame = settled_frame(backend, finger, 0.5)
            shear_mm.append(contact_shear_mm(frame.image, unwarper, table, parallax, region, model))
            reading = read_load_cell(backend, finger, frame.sequence)
            force_n.append(math.hypot(*reading.tangential_n))
    finally:
        backend.close()
    return fit_through_origin(np.array(shear_mm), np.array(force_n), "shear stiffness")


def contact_shear_mm(
    image: np.ndarray,
    unwarper: Unwarper,
    table: ReferenceTable,
    parallax: ParallaxField,
    region: np.ndarray,
    model: PhotometricModel,
) -> float:
    """How far (mm) the markers in a press's contact have moved in a raw frame, less their
    parallax, as the pipeline measures shear: what a tangential force is fitted against."""
    px_per_mm = unwarper.px_per_mm
    unwarped = unwarper(image)
    match = table.lookup(unwarped)
    background = table.background(match)
    measured = np.where(region[..., None], unwarped, background)
    depth_mm = model.depth(measured, background)
    mask = depth_mm > 0.05
    geometry = measure_marker_geometry(table, region)
    reference = markers.detect(background, mask=region, geometry=geometry)
    current = markers.detect(unwarped, mask=region, geometry=geometry)
    threshold_px = TRACK_THRESHOLD_PER_PITCH * geometry.pitch_px
    track = markers.track(reference, current, threshold_px=threshold_px)
    contact = contact_features(np.where(mask, 1.0, 0.0), px_per_mm, 0.5)
    loaded_px = track.displacement_px - parallax.displacement_px(reference, depth_mm)
    features = shear_features(
        reference,
        loaded_px,
        px_per_mm,
        mask,
        contact.centroid_px if contact.found else None,
        core_radius_mm=SHEAR_CORE_RADIUS_MM,
    )
    return math.hypot(*features.shear_mm)
