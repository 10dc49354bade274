"""The simulated tactile camera: optics, the gel renderer and calibration images."""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
import pytest

from trrg_bt.drivers.sim.tactile.calibration_targets import (
    Checkerboard,
    calibration_poses,
    render_checkerboard,
    tool_poses,
)
from trrg_bt.drivers.sim.tactile.gel_image import (
    GelAppearance,
    GelRenderer,
    encoder_sequence,
    jpeg_round_trip,
)
from trrg_bt.drivers.sim.tactile.optics import TactileOptics

GRID = (141, 81)  # ~0.4 mm x 1.1 deg patch cells


@pytest.fixture(scope="module")
def renderer() -> GelRenderer:
    return GelRenderer()


@pytest.fixture(scope="module")
def optics(renderer) -> TactileOptics:
    return renderer.optics


def arc_offsets_mm(optics, center_uv):
    """Patch-grid points as arc lengths (mm) from `center_uv`, along u and along v."""
    u, v = optics.patch_grid(*GRID)
    grid_u, grid_v = np.meshgrid(u, v, indexing="ij")
    along_u = (grid_u - center_uv[0]) * optics.roller.r0_m * 1000
    along_v = (grid_v - center_uv[1]) * optics.roller.radius_at(grid_u) * 1000
    return along_u, along_v


def ball_depth_m(optics, center_uv, radius_mm=5.0, depth_mm=0.8):
    a, b = arc_offsets_mm(optics, center_uv)
    return np.maximum(0.0, depth_mm - (a * a + b * b) / (2 * radius_mm)) / 1000.0


def pixel_arc_distance_mm(optics, center_uv):
    """For every pixel seeing the gel, the arc distance (mm) of its point from `center_uv`."""
    m = optics.pixel_surface_map
    du = (m.u_rad - center_uv[0]) * optics.roller.r0_m
    dv = (m.v_rad - center_uv[1]) * optics.roller.radius_at(m.u_rad)
    return np.hypot(du, dv) * 1000


# --- optics -----------------------------------------------------------------------------
def test_lens_is_a_120_degree_camera_at_640_by_480(optics):
    horizontal, vertical, diagonal = optics.lens.field_of_view_deg()
    assert diagonal == pytest.approx(120.0, abs=1.5)
    assert horizontal > vertical > 70.0
    x = np.linspace(-1.2, 1.2, 7)
    back = optics.lens.undistort(*optics.lens.distort(x, 0.6 * x))
    assert np.allclose(back[0], x, atol=1e-10) and np.allclose(back[1], 0.6 * x, atol=1e-10)


def test_pixels_and_surface_points_map_both_ways(optics):
    m = optics.pixel_surface_map
    rows, cols = np.nonzero(optics.patch_mask())
    pick = np.random.default_rng(0).choice(rows.size, 500, replace=False)
    rows, cols = rows[pick], cols[pick]
    pixels, visible = optics.project_surface(m.u_rad[rows, cols], m.v_rad[rows, cols])
    assert visible.all()
    assert np.abs(pixels - np.stack([cols, rows], axis=1)).max() < 1e-6


def test_the_whole_patch_and_the_encoder_band_are_in_view(optics):
    u, v = optics.patch_grid(40, 30)
    grid_u, grid_v = np.meshgrid(u, v, indexing="ij")
    pixels, visible = optics.project_surface(grid_u, grid_v)
    assert visible.all()
    assert (pixels >= 0).all() and (pixels[..., 0] < 640).all() and (pixels[..., 1] < 480).all()
    patch, band = optics.patch_mask(), optics.encoder_mask()
    assert patch.sum() > 0.25 * patch.size and band.sum() > 5000
    assert not (band & ~patch).any()
    density = optics.pixel_density_px_per_mm(grid_u, grid_v)
    assert density.min() > 4.0  # markers 1.6-2 mm apart stay >= 6 px apart


# --- frames -------------------------------------------------------------------------------
def test_a_frame_is_640_by_480_rgb_bytes(renderer):
    frame = renderer.render(roller_angle_rad=0.3, rng=np.random.default_rng(1))
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    gel = renderer.optics.patch_mask()
    assert 60 < frame[gel].mean() < 200  # exposed sensibly, neither black nor saturated


def test_same_seed_same_frame_other_seed_other_noise(renderer):
    depth = ball_depth_m(renderer.optics, (0.0, 0.0))
    first = renderer.render(depth, None, 0.5, np.random.default_rng(11))
    again = renderer.render(depth, None, 0.5, np.random.default_rng(11))
    other = renderer.render(depth, None, 0.5, np.random.default_rng(12))
    assert np.array_equal(first, again)
    changed = np.abs(first.astype(int) - other).mean()
    assert 0.5 < changed < 4.0  # noise only: about the read noise's size


def test_zero_depth_is_the_reference_plus_noise(renderer):
    zeros = np.zeros(GRID)
    flat = renderer.render(zeros, None, 1.0, np.random.default_rng(3), jpeg_quality=None)
    reference = renderer.render(None, None, 1.0, np.random.default_rng(3), jpeg_quality=None)
    clean = renderer.render(None, None, 1.0, None, jpeg_quality=None)
    assert np.array_equal(flat, reference)
    noise = (reference.astype(float) - clean)[renderer.optics.patch_mask()]
    assert abs(noise.mean()) < 0.2
    assert noise.std() == pytest.approx(renderer.appearance.noise_dn, rel=0.2)


def test_an_indentation_changes_the_image_where_and_only_where_it_touches(renderer):
    optics = renderer.optics
    center = (0.05, 0.1)
    depth = ball_depth_m(optics, center, radius_mm=5.0, depth_mm=0.8)
    contact_mm = math.sqrt(2 * 5.0 * 0.8)
    kwargs = {"roller_angle_rad": 0.2, "jpeg_quality": None}
    pressed = renderer.render(depth, None, rng=np.random.default_rng(4), **kwargs)
    flat = renderer.render(None, None, rng=np.random.default_rng(4), **kwargs)
    changed = np.abs(pressed.astype(int) - flat).max(axis=2) > 3
    distance = pixel_arc_distance_mm(optics, center)
    with np.errstate(invalid="ignore"):
        assert changed.sum() > 300
        assert distance[changed].max() < contact_mm + 1.8  # + the line of sight's slant
        inner = distance < 0.7 * contact_mm
        assert changed[inner].mean() > 0.8


def test_red_and_blue_shade_opposite_sides_of_a_dent(renderer):
    optics = renderer.optics
    center = (0.0, 0.0)
    depth = ball_depth_m(optics, center, radius_mm=6.0, depth_mm=0.6)
    pressed = renderer.render(depth, None, 0.0, None, jpeg_quality=None).astype(float)
    flat = renderer.render(None, None, 0.0, None, jpeg_quality=None).astype(float)
    v = optics.pixel_surface_map.v_rad
    near = pixel_arc_distance_mm(optics, center) < 4.0

    def brighter_side(channel):
        diff = (pressed - flat)[..., channel][near]
        gain, loss = diff > 4, diff < -4
        return np.mean(v[near][gain]) - np.mean(v[near][loss])

    # the red bar lights the dent's wall on the +v side, the blue bar the -v wall
    assert brighter_side(0) > 0.01
    assert brighter_side(2) < -0.01


def detect_markers(frame):
    """Centroids (N x 2, px) of the dark dots: pixels much darker than their surroundings."""
    gray = frame.astype(np.float32).mean(axis=2)
    surround = cv2.morphologyEx(gray, cv2.MORPH_CLOSE, np.ones((11, 11), np.uint8))
    dark = (gray < 0.5 * surround).astype(np.uint8)
    count, _, stats, centroids = cv2.connectedComponentsWithStats(dark)
    area = stats[1:, cv2.CC_STAT_AREA]
    return centroids[1:][(area >= 3) & (area <= 120)]


def test_markers_move_by_the_commanded_shear(renderer):
    optics = renderer.optics
    shift_mm = (0.35, 0.5)  # along u, along v
    shear = np.zeros((*GRID, 2))
    shear[..., 0], shear[..., 1] = shift_mm[0] / 1000, shift_mm[1] / 1000
    before = detect_markers(renderer.render(None, None, 0.0, None, jpeg_quality=None))
    after = detect_markers(renderer.render(None, shear, 0.0, None, jpeg_quality=None))
    m = optics.pixel_surface_map
    col, row = np.round(before).astype(int).T
    u, v = m.u_rad[row, col], m.v_rad[row, col]
    keep = (np.abs(v) < math.radians(38)) & (u > optics.encoder_band_u_rad[1] + 0.02)
    keep &= u < optics.u_range_rad[1] - 0.02
    u, v, seen = u[keep], v[keep], before[keep]
    assert seen.shape[0] > 200
    # where each marker should be: its point moved along the surface, projected again
    start, _ = optics.project_surface(u, v)
    moved_u = u + shift_mm[0] / 1000 / optics.roller.r0_m
    moved_v = v + shift_mm[1] / 1000 / optics.roller.radius_at(u)
    target, _ = optics.project_surface(moved_u, moved_v)
    predicted = target - start
    nearest = after[np.argmin(np.linalg.norm(after[None] - target[:, None], axis=2), axis=1)]
    error = np.linalg.norm((nearest - seen) - predicted, axis=1)
    assert np.linalg.norm(predicted, axis=1).min() > 2.0  # a visible move
    assert np.median(error) < 0.2 and error.max() < 0.8


def test_a_turn_by_one_marker_pitch_repeats_the_markers_but_not_the_encoder(renderer):
    optics = renderer.optics
    pitch = 2 * math.pi / renderer.appearance.marker_columns
    first = renderer.render(None, None, 0.7, None, jpeg_quality=None).astype(int)
    turned = renderer.render(None, None, 0.7 + pitch, None, jpeg_quality=None).astype(int)
    half = renderer.render(None, None, 0.7 + pitch / 2, None, jpeg_quality=None).astype(int)
    band = optics.encoder_mask()
    u = optics.pixel_surface_map.u_rad
    with np.errstate(invalid="ignore"):
        markers = optics.patch_mask() & (u > optics.encoder_band_u_rad[1] + 0.01)
    assert np.abs(first - turned)[markers].mean() < 0.5
    assert np.abs(first - half)[markers].mean() > 10  # the markers did move
    assert np.abs(first - turned)[band].mean() > 15


def test_the_encoder_band_tells_the_roller_angle(renderer):
    """As perception will: a table of band images while the roller turns, then the nearest
    (L2) table entry for noisy, compressed frames at other angles."""
    band = renderer.optics.encoder_mask()
    step = math.radians(1.0)
    table_angles = np.arange(360) * step
    table = (
        np.stack(
            [renderer.render(None, None, a, None, jpeg_quality=None)[band] for a in table_angles]
        )
        .reshape(len(table_angles), -1)
        .astype(np.float32)
    )
    rng = np.random.default_rng(5)
    for angle in rng.uniform(0, 2 * math.pi, 12):
        seen = renderer.render(None, None, angle, rng)[band].ravel().astype(np.float32)
        best = table_angles[np.argmin(((table - seen) ** 2).sum(axis=1))]
        error = (best - angle + math.pi) % (2 * math.pi) - math.pi
        assert abs(error) <= step


def test_encoder_sequence_windows_are_unique():
    bits = encoder_sequence(127)
    windows = {tuple(np.roll(bits, -k)[:7]) for k in range(127)}
    assert len(windows) == 127 and bits.sum() == 64


def test_jpeg_compression_is_applied(renderer):
    rng_seed = 9
    raw = renderer.render(None, None, 0.4, np.random.default_rng(rng_seed), jpeg_quality=None)
    streamed = renderer.render(None, None, 0.4, np.random.default_rng(rng_seed))
    assert np.array_equal(streamed, jpeg_round_trip(raw, 80))
    difference = np.abs(streamed.astype(int) - raw)
    assert 0.3 < difference.mean() < 4.0
    low = renderer.render(None, None, 0.4, np.random.default_rng(rng_seed), jpeg_quality=20)
    assert np.abs(low.astype(int) - raw).mean() > difference.mean()


def test_a_reused_untouched_gel_frame_is_the_frame_rendered_afresh(optics):
    """The untouched gel's noiseless frame is kept by the print's shift: frames of a
    still roller, of one turned by a whole turn, a hair away (the same shift) or a
    fraction of a texel away are those of a renderer that keeps none, and a frame
    handed out is the caller's own."""
    kept, fresh = GelRenderer(optics), GelRenderer(optics)
    angles = (0.3, 0.3, 0.3 + 2 * math.pi, 0.3 + 1e-18, 0.3005, 1.2, -0.4, 2.5, 0.7, 0.3)
    for k, angle in enumerate(angles):
        for rng_seed, quality in ((k, 80), (None, None)):
            frame = kept.render(None, None, angle, _rng(rng_seed), quality)
            fresh._flat_frames.clear()  # renders from scratch
            expected = fresh.render(None, None, angle, _rng(rng_seed), quality)
            assert np.array_equal(frame, expected), angle
        frame[:] = 0  # the clean frame is the caller's own: the kept one is unchanged
    assert not np.array_equal(
        kept.render(None, None, 0.3, None, None), kept.render(None, None, 0.3005, None, None)
    )


def _rng(seed: int | None) -> np.random.Generator | None:
    return None if seed is None else np.random.default_rng(seed)


def test_bad_maps_are_refused_with_the_reason(renderer):
    with pytest.raises(ValueError, match=">= 0"):
        renderer.render(-np.ones(GRID) * 1e-4)
    with pytest.raises(ValueError, match="n_u x n_v x 2"):
        renderer.render(None, np.zeros(GRID))
    with pytest.raises(ValueError, match="share the patch grid"):
        renderer.render(np.zeros(GRID), np.zeros((10, 10, 2)))


def test_appearance_changes_the_print(optics):
    plain = GelRenderer(optics, GelAppearance(marker_rows=0))
    frame = plain.render(None, None, 0.0, None, jpeg_quality=None)
    assert len(detect_markers(frame[:, 120:])) == 0  # no markers outside the encoder's end


# --- calibration ----------------------------------------------------------------------------
def test_camera_calibration_from_checkerboard_images_recovers_the_lens(optics):
    board = Checkerboard()
    rng = np.random.default_rng(21)
    object_points, image_points = [], []
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    for pose in calibration_poses(optics, board, 10, rng):
        gray = cv2.cvtColor(render_checkerboard(optics, board, pose, rng), cv2.COLOR_RGB2GRAY)
        found, corners = cv2.findChessboardCorners(gray, board.pattern_size)
        assert found
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
        object_points.append(board.object_points())
        image_points.append(corners)
    rms, camera, distortion, _, _ = cv2.calibrateCamera(
        object_points, image_points, (640, 480), None, None
    )
    truth = optics.lens.camera_matrix()
    assert rms < 0.3
    for row, col in ((0, 0), (1, 1), (0, 2), (1, 2)):
        assert camera[row, col] == pytest.approx(truth[row, col], rel=0.02)
    assert distortion.ravel()[0] == pytest.approx(optics.lens.k1, abs=0.03)


def test_the_calibration_tool_poses_are_seen_whole(optics):
    board = Checkerboard()
    for pose in tool_poses(optics, board):
        gray = cv2.cvtColor(render_checkerboard(optics, board, pose), cv2.COLOR_RGB2GRAY)
        found, corners = cv2.findChessboardCorners(gray, board.pattern_size)
        assert found
        expected, visible = optics.project_points(pose.transform(board.object_points()))
        assert visible.all()
        # the same corners, whichever corner OpenCV chose to start from
        got = corners.reshape(board.pattern_size[1], board.pattern_size[0], 2)
        expected = expected.reshape(got.shape)
        orders = (got, got[::-1], got[:, ::-1], got[::-1, ::-1])
        assert min(np.abs(g - expected).max() for g in orders) < 0.5


# --- speed ---------------------------------------------------------------------------------
def test_time_per_frame_is_reported(renderer):
    """Not asserted (machines differ): printed for the record, pytest -s shows it."""
    depth = ball_depth_m(renderer.optics, (0.02, 0.1))
    shear = np.zeros((*GRID, 2))
    shear[depth > 0] = (0.0, 2e-4)
    rng = np.random.default_rng(0)
    timings = {}
    for name, kwargs in (
        ("no contact, no JPEG", {"jpeg_quality": None}),
        ("ball + shear, no JPEG", {"depth_m": depth, "shear_m": shear, "jpeg_quality": None}),
        ("ball + shear, JPEG 80", {"depth_m": depth, "shear_m": shear}),
    ):
        best = math.inf
        for _ in range(5):
            start = time.perf_counter()
            for k in range(10):
                renderer.render(roller_angle_rad=0.01 * k, rng=rng, **kwargs)
            best = min(best, (time.perf_counter() - start) / 10)
        timings[name] = best * 1000
    print("\nms per frame:", {k: round(v, 2) for k, v in timings.items()})
    assert all(t > 0 for t in timings.values())
