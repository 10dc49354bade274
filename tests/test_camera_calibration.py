"""Tactile camera calibration from simulated checkerboard images, scored against the
simulator's ground-truth optics (which the calibration itself never sees)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from trrg_bt.drivers.sim.tactile import calibration_targets
from trrg_bt.drivers.sim.tactile.calibration_targets import (
    calibration_poses,
    reaching_poses,
    render_checkerboard,
)
from trrg_bt.drivers.sim.tactile.optics import MOUNTED_OPTICS, TactileOptics
from trrg_bt.hand_model import calibration_board
from trrg_bt.hand_model.calibration_board import BoardPose, Checkerboard, facing_pose
from trrg_bt.hand_model.rotations import rotation_angle
from trrg_bt.sensors.calibration.camera import (
    FORMAT_VERSION,
    STATOR_REFLECTION,
    CameraCalibration,
    calibrate_camera,
)
from trrg_bt.sensors.calibration.store import CalibrationError

SEED = 1
RANDOM_VIEWS = 10


# --- views from the simulator -----------------------------------------------------------
@dataclass(frozen=True)
class SimViews:
    optics: TactileOptics
    board: Checkerboard
    free_images: tuple[np.ndarray, ...]
    tool_images: tuple[np.ndarray, ...]
    tool_poses: tuple[BoardPose, ...]


@functools.lru_cache(maxsize=1)
def ground_truth_optics() -> TactileOptics:
    return TactileOptics()


@functools.lru_cache(maxsize=2)
def sim_views(seed: int = SEED, finger: str | None = None) -> SimViews:
    """Noisy, JPEG-compressed calibration images: random and reaching free views, and the
    calibration tool's two views; of the drawn sensor, or of `finger`'s as mounted."""
    optics = ground_truth_optics() if finger is None else MOUNTED_OPTICS[finger]
    board = Checkerboard()
    rng = np.random.default_rng(seed)
    free_poses = calibration_poses(optics, board, RANDOM_VIEWS, rng)
    free_poses += reaching_poses(optics, board, rng)
    tool_poses = tuple(calibration_board.tool_poses(board, optics.roller))
    return SimViews(
        optics=optics,
        board=board,
        free_images=tuple(render_checkerboard(optics, board, p, rng) for p in free_poses),
        tool_images=tuple(render_checkerboard(optics, board, p, rng) for p in tool_poses),
        tool_poses=tool_poses,
    )


@functools.lru_cache(maxsize=2)
def sim_calibration(seed: int = SEED, finger: str | None = None) -> CameraCalibration:
    views = sim_views(seed, finger)
    return calibrate_camera(
        views.free_images, views.tool_images, views.board, views.tool_poses, skip_undetected=True
    )


@pytest.fixture(scope="module")
def views() -> SimViews:
    return sim_views(SEED)


@pytest.fixture(scope="module")
def calibration() -> CameraCalibration:
    return sim_calibration(SEED)


def true_stator_to_camera(optics: TactileOptics) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's (A, b), X_camera = A X_stator + b, mirror included."""
    mirror = optics.mirror
    householder = np.eye(3) - 2 * np.outer(mirror.normal, mirror.normal)
    shift = 2 * (mirror.point_m @ mirror.normal) * mirror.normal
    rotation = optics.camera_rotation
    return rotation @ householder, rotation @ (shift - optics.camera_center)


# --- the calibration tool is one definition ---------------------------------------------
def test_the_simulator_renders_the_published_tool():
    assert calibration_targets.Checkerboard is calibration_board.Checkerboard
    assert calibration_targets.BoardPose is calibration_board.BoardPose
    optics = ground_truth_optics()
    ours = calibration_board.tool_poses(Checkerboard(), optics.roller)
    sims = calibration_targets.tool_poses(optics, Checkerboard())
    for a, b in zip(ours, sims, strict=True):
        assert np.array_equal(a.rotation, b.rotation) and np.array_equal(a.origin_m, b.origin_m)
    flat = ours[0].transform(Checkerboard().object_points()).mean(axis=0)
    assert flat == pytest.approx([optics.roller.mid_radius_m, 0.0, 0.0], abs=1e-9)


# --- fit ----------------------------------------------------------------------------------
def test_reprojection_error_is_subpixel(calibration):
    q = calibration.quality
    print(
        f"\nreprojection RMS {calibration.reprojection_rms_px:.3f} px; free views"
        f" {min(q.free_view_rms_px):.3f}..{max(q.free_view_rms_px):.3f} px; tool views"
        f" {', '.join(f'{e:.3f}' for e in q.tool_view_rms_px)} px; {q.rejected_corners}"
        f" corners rejected; free views skipped {q.skipped_free_views}"
    )
    assert calibration.reprojection_rms_px < 0.3
    assert q.reprojection_rms_px == calibration.reprojection_rms_px
    assert max(q.free_view_rms_px) < 0.3 and max(q.tool_view_rms_px) < 0.3
    assert q.rejected_corners <= 5 and len(q.skipped_free_views) <= 3


def test_intrinsics_match_the_sim_lens(calibration):
    lens = ground_truth_optics().lens
    camera = calibration.camera_matrix
    for got, truth in ((camera[0, 0], lens.fx_px), (camera[1, 1], lens.fy_px)):
        assert got == pytest.approx(truth, abs=1.5)
    assert camera[0, 2] == pytest.approx(lens.cx_px, abs=1.0)
    assert camera[1, 2] == pytest.approx(lens.cy_px, abs=1.0)
    assert len(calibration.distortion) == 5
    assert calibration.distortion[0] == pytest.approx(lens.k1, abs=0.01)
    # the lens model as a whole, over the field the corners covered
    x, y = np.meshgrid(np.linspace(-1.2, 1.2, 25), np.linspace(-0.9, 0.9, 19))
    truth = lens.to_pixels(x, y)
    seen = calibration.within_corner_hull(truth)
    got, _ = cv2.projectPoints(
        np.stack([x, y, np.ones_like(x)], -1).reshape(-1, 1, 3),
        np.zeros(3),
        np.zeros(3),
        camera,
        calibration.distortion,
    )
    error = np.linalg.norm(got.reshape(truth.shape) - truth, axis=-1)[seen]
    assert seen.sum() > 100 and error.max() < 0.5


def test_the_extrinsic_is_the_mirror_view(calibration):
    optics = ground_truth_optics()
    true_linear, true_offset = true_stator_to_camera(optics)
    linear, offset = calibration.stator_to_camera()
    assert calibration.mirrored and np.linalg.det(linear) == pytest.approx(-1.0)
    assert np.linalg.det(calibration.rotation) == pytest.approx(1.0)
    assert np.array_equal(calibration.reflection, STATOR_REFLECTION)
    # R F against the simulator's camera rotation times the mirror's Householder matrix
    assert math.degrees(rotation_angle(linear.T @ true_linear)) < 0.1
    assert np.linalg.norm(offset - true_offset) < 1e-4
    true_center = optics.mirror.reflect_points(optics.camera_center)
    assert np.linalg.norm(calibration.virtual_camera_center_m - true_center) < 1e-4
    q = calibration.quality
    print(
        f"\ntool views: extrinsic spread {math.degrees(q.tool_view_spread_rad):.3f} deg,"
        f" {q.tool_view_spread_m * 1000:.3f} mm; labelling margin {q.label_margin:.0f}x"
    )
    assert q.tool_view_spread_rad < math.radians(0.2) and q.tool_view_spread_m < 2e-4
    assert q.label_margin > 10


def test_calibration_finds_the_camera_where_it_was_mounted_not_where_drawn():
    """Finger B's simulated camera sits 0.5 mm and 1.6 deg off the drawing: calibrating
    from its images finds it as mounted, to a tenth of what it is off by."""
    mounted, drawn = MOUNTED_OPTICS["B"], ground_truth_optics()
    linear, offset = sim_calibration(SEED, "B").stator_to_camera()
    mounted_linear, mounted_offset = true_stator_to_camera(mounted)
    drawn_linear, drawn_offset = true_stator_to_camera(drawn)
    off_drawing_deg = math.degrees(rotation_angle(drawn_linear.T @ mounted_linear))
    assert off_drawing_deg > 1.0 and np.linalg.norm(drawn_offset - mounted_offset) > 3e-4
    assert math.degrees(rotation_angle(linear.T @ mounted_linear)) < 0.1
    assert np.linalg.norm(offset - mounted_offset) < 1e-4


def test_project_agrees_with_the_sim(calibration, views):
    optics = views.optics
    corners = views.board.object_points()
    for pose in [*views.tool_poses, facing_pose(views.board, (0.018, 0.002, 0.004))]:
        points = pose.transform(corners)
        truth, visible = optics.project_points(points)
        assert visible.all() and calibration.projection_valid(points).all()
        assert np.abs(calibration.project(points) - truth).max() < 0.2
    assert calibration.project(np.zeros((0, 3))).shape == (0, 2)
    behind = calibration.virtual_camera_center_m - 0.01 * calibration.stator_to_camera()[0][2]
    assert not calibration.projection_valid(behind)


# --- files --------------------------------------------------------------------------------
def test_save_and_load_round_trip(calibration, tmp_path):
    path = calibration.save(tmp_path / "camera_a.npz")
    loaded = CameraCalibration.load(path)
    for name in ("camera_matrix", "distortion", "rotation", "translation_m", "reflection"):
        assert np.array_equal(getattr(loaded, name), getattr(calibration, name))
    assert loaded.image_size_px == (640, 480)
    assert loaded.reprojection_rms_px == calibration.reprojection_rms_px
    assert loaded.quality == calibration.quality
    points = calibration_board.tool_poses()[1].transform(Checkerboard().object_points())
    assert np.array_equal(loaded.project(points), calibration.project(points))


def test_load_says_what_is_wrong_with_a_file(calibration, tmp_path):
    with pytest.raises(FileNotFoundError):
        CameraCalibration.load(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("not a calibration")
    with pytest.raises(CalibrationError, match="text.npz: not a camera calibration"):
        CameraCalibration.load(tmp_path / "text.npz")
    path = calibration.save(tmp_path / "future.npz")
    data = dict(np.load(path))
    np.savez(path, **{**data, "format_version": np.array(FORMAT_VERSION + 1)})
    with pytest.raises(CalibrationError, match=f"of format {FORMAT_VERSION + 1}; this code"):
        CameraCalibration.load(path)
    del data["distortion"]
    np.savez(path, **data)
    with pytest.raises(CalibrationError, match="future.npz: calibration file lacks distortion"):
        CameraCalibration.load(path)


def test_image_size_is_checked_on_use(calibration):
    calibration.check_image_size(640, 480)
    with pytest.raises(
        CalibrationError, match="frame is 320 x 240 px but the camera was calibrated at 640 x 480"
    ):
        calibration.check_image_size(320, 240, "frame")


# --- bad input ----------------------------------------------------------------------------
def _few_views(views: SimViews):
    return list(views.free_images[:4]), list(views.tool_images)


def test_a_view_without_a_board_is_named(views):
    free, tool = _few_views(views)
    blank = np.full_like(free[0], 90)
    with pytest.raises(
        CalibrationError, match=r"tool view 1: no 8 x 7 \(inner corners\) checkerboard found"
    ):
        calibrate_camera(free, [tool[0], blank], views.board, views.tool_poses)
    with pytest.raises(CalibrationError, match="free view 2: no 8 x 7"):
        calibrate_camera([*free[:2], blank, *free[2:]], tool, views.board, views.tool_poses)
    calibration = calibrate_camera(
        [*free[:2], blank, *free[2:]], tool, views.board, views.tool_poses, skip_undetected=True
    )
    assert calibration.quality.skipped_free_views == (2,)


def test_views_must_share_one_size(views):
    free, tool = _few_views(views)
    with pytest.raises(
        CalibrationError, match=r"free view 1 has shape \(240, 320, 3\), the first view 480 x 640"
    ):
        calibrate_camera([free[0], free[1][::2, ::2]], tool, views.board, views.tool_poses)
    with pytest.raises(CalibrationError, match="free view 0: expected an 8-bit image"):
        calibrate_camera([free[0].astype(np.float32)], tool, views.board, views.tool_poses)


def test_the_tool_needs_two_views_paired_with_their_poses(views):
    free, tool = _few_views(views)
    with pytest.raises(CalibrationError, match="need at least two tool views"):
        calibrate_camera(free, tool[:1], views.board, views.tool_poses[:1])
    with pytest.raises(CalibrationError, match="2 tool views but 1 tool poses"):
        calibrate_camera(free, tool, views.board, views.tool_poses[:1])
    swapped = views.tool_poses[::-1]
    with pytest.raises(
        CalibrationError,
        match="fit the tool poses only with the camera away from the roller.s bottom",
    ):
        calibrate_camera(free, tool, views.board, swapped)


def test_a_mirror_view_cannot_be_fitted_as_a_direct_one(views):
    """Without the reflection no rotation fits both tool views: the mirror must be modelled."""
    free, tool = _few_views(views)
    with pytest.raises(
        CalibrationError, match="only with the camera away from the roller.s bottom .-z. end"
    ):
        calibrate_camera(free, tool, views.board, views.tool_poses, mirrored=False)


def test_unknown_distortion_model_is_refused(views):
    free, tool = _few_views(views)
    with pytest.raises(CalibrationError, match="unknown distortion_model 'fisheye'"):
        calibrate_camera(free, tool, views.board, views.tool_poses, distortion_model="fisheye")
