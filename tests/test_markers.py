"""The marker stage: detection in synthetic tactile images, and Random Optimization tracking
against the nearest-neighbour baseline on synthetic marker grids with known motion."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from trrg_bt.sensors.markers import (
    MarkerTrack,
    ReferenceMarkers,
    detect,
    random_optimization,
    reference_markers,
    track,
    track_nearest,
)

PITCH_PX = 16.0  # 2 mm at 8 px/mm
WINDOW_PX = (450.0, 280.0)  # the unwarped image, (width, height)
MARGIN_PX = 3.0  # markers this close to the image edge are not detected


# ------------------------------------------------------------------- synthetic marker sets


def lattice() -> np.ndarray:
    """The gel's markers around the window: 16 rows x 26 columns inside it, more outside
    so that markers enter when the gel moves."""
    cols, rows = np.meshgrid(np.arange(-4, 30), np.arange(-3, 19))
    return np.column_stack([cols.ravel(), rows.ravel()]) * PITCH_PX + [25.0, 20.0]


def uniform(shift):
    return lambda xy: np.broadcast_to(np.asarray(shift, float), xy.shape)


def rotation(degrees, about=(225.0, 140.0)):
    """Torsion: the gel turned about a point."""

    def field(xy):
        c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
        r = xy - about
        return np.column_stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]]) - r

    return field


def shear_bump(amplitude, direction=(1.0, 0.0), at=(225.0, 140.0), sigma=40.0):
    """A Gaussian patch of the gel dragged along `direction` (an object pressed and slid)."""
    unit = np.asarray(direction, float) / np.linalg.norm(direction)

    def field(xy):
        g = np.exp(-((xy - at) ** 2).sum(axis=1) / (2 * sigma**2))
        return amplitude * g[:, None] * unit

    return field


def combined(*fields):
    return lambda xy: sum(f(xy) for f in fields)


def in_window(xy):
    w, h = WINDOW_PX
    x, y = xy[:, 0], xy[:, 1]
    return (x > MARGIN_PX) & (x < w - MARGIN_PX) & (y > MARGIN_PX) & (y < h - MARGIN_PX)


def frame_pair(rng, field, noise_px=0.1, missing=0.01, spurious=0.01):
    """Reference and current detections of the lattice moved by `field`, cropped to the
    window, with detection noise (RMS, px), missed markers and spurious detections.

    Returns (reference_xy, current_xy, true match per reference marker, true displacement).
    """
    gel = lattice()
    moved = gel + field(gel)
    seen_ref = in_window(gel) & (rng.random(len(gel)) > missing)
    seen_cur = in_window(moved) & (rng.random(len(gel)) > missing)
    sigma = noise_px / np.sqrt(2)
    ref = gel[seen_ref] + rng.normal(0, sigma, (seen_ref.sum(), 2))
    cur = moved[seen_cur] + rng.normal(0, sigma, (seen_cur.sum(), 2))
    ids = np.flatnonzero(seen_cur)
    n_spurious = rng.binomial(len(cur), spurious)
    cur = np.vstack(
        [cur, rng.uniform(MARGIN_PX, np.subtract(WINDOW_PX, MARGIN_PX), (n_spurious, 2))]
    )
    ids = np.concatenate([ids, np.full(n_spurious, -1)])
    shuffle = rng.permutation(len(cur))
    cur, ids = cur[shuffle], ids[shuffle]
    where = {marker: j for j, marker in enumerate(ids) if marker >= 0}
    truth = np.array([where.get(marker, -1) for marker in np.flatnonzero(seen_ref)])
    return ref, cur, truth, (moved - gel)[seen_ref]


def mismatch_rate(result: MarkerTrack, truth) -> float:
    """Share of reference markers given the wrong partner (or a partner where there is none,
    or none where there is one)."""
    return float(np.mean(result.match != truth))


def displacement_error_px(result: MarkerTrack, truth, true_disp) -> np.ndarray:
    right = (result.match == truth) & (truth >= 0)
    return np.linalg.norm(result.displacement_px[right] - true_disp[right], axis=1)


def run(field, seeds, **track_args):
    """Mismatch rates (RO, NN) and RO displacement errors over one frame pair per seed."""
    ro_wrong = nn_wrong = total = 0
    errors = []
    for seed in seeds:
        ref, cur, truth, true_disp = frame_pair(np.random.default_rng(seed), field)
        ro = track(ref, cur, seed=seed, **track_args)
        nn = track_nearest(ref, cur, max_distance_px=PITCH_PX / 2)
        ro_wrong += np.count_nonzero(ro.match != truth)
        nn_wrong += np.count_nonzero(nn.match != truth)
        total += len(ref)
        errors.append(displacement_error_px(ro, truth, true_disp))
    return ro_wrong / total, nn_wrong / total, np.concatenate(errors)


# ------------------------------------------------------------------------------ tracking


@pytest.mark.parametrize("shift", [(0.0, 0.0), (3.0, 0.0), (0.0, -5.0), (7.0, 0.0), (-7.5, 0.0)])
def test_uniform_motion_up_to_half_a_pitch_is_tracked(shift):
    ro_rate, _, errors = run(uniform(shift), seeds=[1, 2])
    assert ro_rate <= 0.005
    assert np.sqrt(np.mean(errors**2)) <= 0.2


def test_torsion_about_a_point():
    ro_rate, nn_rate, errors = run(combined(uniform((4.0, 0.0)), rotation(2.5)), seeds=[3, 4])
    assert ro_rate <= 0.005
    assert nn_rate > 0.05  # the corners move by more than half a pitch
    assert np.sqrt(np.mean(errors**2)) <= 0.2


def test_hard_case_beats_nearest_neighbour():
    """Rolling by nearly half a pitch with an object's shear on top: the sheared patch moves
    by more than half a pitch, where nearest matching jumps to the next marker."""
    field = combined(uniform((7.0, 0.5)), shear_bump(4.5, direction=(1.0, 0.3)), rotation(0.8))
    ro_rate, nn_rate, errors = run(field, seeds=range(10, 16))
    assert ro_rate <= 0.005
    assert nn_rate >= 0.05
    assert np.sqrt(np.mean(errors**2)) <= 0.2


def test_near_half_a_pitch_the_smaller_of_two_grid_aligned_motions_wins():
    """Rolling 7.5 px a frame while twisting: half the gel moves by more than half a pitch,
    and the motion one grid step the other way fits the markers about as well."""
    for turn in (1.5, -1.5):
        field = combined(uniform((0.0, -7.5)), rotation(turn))
        ro_rate, nn_rate, errors = run(field, seeds=[30, 31])
        assert ro_rate <= 0.005
        assert nn_rate > 0.2
        assert np.sqrt(np.mean(errors**2)) <= 0.2


def test_markers_that_leave_get_their_neighbours_displacement():
    ref, cur, truth, true_disp = frame_pair(np.random.default_rng(5), uniform((7.0, 0.0)))
    result = track(ref, cur)
    gone = truth < 0
    assert gone.sum() >= 14  # a column left the window
    assert np.array_equal(result.matched, result.match >= 0)
    assert not result.matched[gone].any()
    filled = np.linalg.norm(result.displacement_px[gone] - true_disp[gone], axis=1)
    assert filled.max() < 0.5


def test_same_seed_same_result_and_seeds_agree_on_easy_frames():
    ref, cur, truth, _ = frame_pair(np.random.default_rng(6), uniform((5.0, 1.0)))
    a, b = track(ref, cur, seed=3), track(ref, cur, seed=3)
    assert np.array_equal(a.match, b.match)
    assert np.array_equal(a.displacement_px, b.displacement_px)
    assert a.loss == b.loss
    for seed in range(4):
        assert mismatch_rate(track(ref, cur, seed=seed), truth) <= 0.005


def test_loss_is_the_papers_objective():
    ref, cur, truth, _ = frame_pair(np.random.default_rng(7), uniform((6.0, 0.0)))
    k_mismatch, radius = 15.0, 20.0
    result = track(ref, cur, k_mismatch=k_mismatch, neighbour_radius_px=radius)
    d = result.displacement_px
    pairs = cKDTree(ref).query_pairs(radius, output_type="ndarray")
    smooth = 2 * np.linalg.norm(d[pairs[:, 0]] - d[pairs[:, 1]], axis=1).sum()
    assert result.smoothness_loss == pytest.approx(smooth)
    assert result.loss == pytest.approx(smooth + k_mismatch * result.n_unmatched)
    assert mismatch_rate(result, truth) <= 0.005


def test_unmatched_fill_is_the_mean_of_matched_neighbours():
    ref = np.array([[0.0, 0.0], [16.0, 0.0], [32.0, 0.0], [16.0, 16.0]])
    cur = np.array([[2.0, 0.0], [34.0, 0.0], [18.0, 16.5]])  # ref 1's marker is missing
    result = track(ref, cur, neighbour_radius_px=17.0)
    assert result.match.tolist() == [0, -1, 1, 2]
    assert result.displacement_px[1] == pytest.approx([2.0, 0.5 / 3])


def test_one_to_one():
    rng = np.random.default_rng(8)
    ref, cur, _, _ = frame_pair(rng, combined(uniform((7.5, 0.0)), shear_bump(5.0)), spurious=0.05)
    for result in (track(ref, cur), track_nearest(ref, cur, PITCH_PX / 2)):
        taken = result.match[result.matched]
        assert len(np.unique(taken)) == len(taken)


def test_a_prepared_reference_gives_the_same_result():
    ref, cur, _, _ = frame_pair(np.random.default_rng(9), rotation(1.5))
    prepared = reference_markers(ref)
    assert isinstance(prepared, ReferenceMarkers)
    assert len(prepared) == len(ref)
    assert prepared.spacing_px == pytest.approx(PITCH_PX, abs=0.3)
    a, b = track(ref, cur, seed=2), track(prepared, cur, seed=2)
    assert np.array_equal(a.match, b.match)
    assert a.loss == b.loss
    with pytest.raises(ValueError, match="pass it there"):
        track(prepared, cur, neighbour_radius_px=20.0)


def test_a_call_is_the_same_whatever_ran_before_it_and_in_any_thread():
    """The sampler's lookup tables are kept between calls: none may leak into the next."""
    rng = np.random.default_rng(31)
    problems = [frame_pair(rng, combined(uniform((7.0, 2.0)), rotation(1.5)))[:2]]
    problems.append(frame_pair(rng, shear_bump(4.5))[:2])
    small_ref, small_cur = problems[1]
    problems.append((small_ref[:40], small_cur[:60]))  # fewer markers, smaller tables
    alone = [track(ref, cur, seed=k) for k, (ref, cur) in enumerate(problems)]
    for k, (ref, cur) in reversed(list(enumerate(problems))):
        assert np.array_equal(track(ref, cur, seed=k).match, alone[k].match)
    tables = random_optimization._SCRATCH.tables  # all back to their fill values between calls
    assert set(tables) == {"entry", "first", "taken"}
    assert (tables["entry"] == -1).all() and not tables["taken"].any()
    assert (tables["first"] == np.iinfo(np.int64).max).all()
    results: dict[int, list] = {0: [], 1: []}

    def repeat(worker: int) -> None:
        for _ in range(5):
            for k, (ref, cur) in enumerate(problems):
                results[worker].append(track(ref, cur, seed=k).match)

    threads = [threading.Thread(target=repeat, args=(w,)) for w in results]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for worker in results.values():
        for k, match in enumerate(worker):
            assert np.array_equal(match, alone[k % len(problems)].match)


def test_the_papers_form_without_a_motion_prior_handles_small_motion():
    ro_rate, _, errors = run(uniform((2.0, 1.0)), seeds=[11], prior="none")
    assert ro_rate <= 0.005
    ro_rate, _, _ = run(uniform((2.0, 1.0)), seeds=[11], prior="translation")
    assert ro_rate <= 0.005


def test_nearest_neighbour_baseline():
    ref = np.array([[0.0, 0.0], [16.0, 0.0], [32.0, 0.0]])
    cur = np.array([[9.0, 0.0], [25.0, 0.0], [41.0, 0.0]])  # moved by 9: past half a pitch
    # shortest pairs first: the 7 px ones, which are the wrong partners
    assert track_nearest(ref, cur, max_distance_px=10.0).match.tolist() == [-1, 0, 1]


def test_empty_and_lopsided_inputs():
    ref, cur, truth, _ = frame_pair(np.random.default_rng(12), uniform((3.0, 0.0)))
    empty = track(np.zeros((0, 2)), cur)
    assert empty.match.shape == (0,) and empty.displacement_px.shape == (0, 2)
    assert empty.loss == 0.0
    none_found = track(ref, np.zeros((0, 2)), k_mismatch=10.0)
    assert (none_found.match == -1).all()
    assert none_found.loss == pytest.approx(10.0 * len(ref))
    assert np.all(none_found.displacement_px == 0.0)
    few = track(ref, cur[:10])
    assert 0 < few.matched.sum() <= 10
    right = few.match[few.matched] == truth[few.matched]
    assert right.all()
    single = track([[10.0, 10.0]], [[12.0, 10.0], [40.0, 40.0]])
    assert single.match.tolist() == [0]
    assert single.displacement_px[0] == pytest.approx([2.0, 0.0])
    for empty_nn in (track_nearest([], cur, 8.0), track_nearest(ref, [], 8.0)):
        assert isinstance(empty_nn, MarkerTrack)


def test_bad_inputs_are_rejected_with_the_reason():
    ref, cur, _, _ = frame_pair(np.random.default_rng(13), uniform((1.0, 0.0)))
    bad = cur.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"current_xy has 1 non-finite point\(s\), first at row 4"):
        track(ref, bad)
    with pytest.raises(ValueError, match="reference_xy has 1 non-finite"):
        track_nearest(np.vstack([ref, [np.inf, 0.0]]), cur, 8.0)
    with pytest.raises(ValueError, match=r"must be an \(N, 2\) array"):
        track(ref[:, :1], cur)
    with pytest.raises(ValueError, match="samples must be >= 1"):
        track(ref, cur, samples=0)
    with pytest.raises(ValueError, match="prior must be one of"):
        track(ref, cur, prior="optical flow")
    with pytest.raises(ValueError, match="threshold_px must be > 0"):
        track(ref, cur, threshold_px=0.0)
    with pytest.raises(ValueError, match="max_distance_px must be > 0"):
        track_nearest(ref, cur, 0.0)


# ----------------------------------------------------------------------------- detection


def render_tactile_image(rng, shift=(0.0, 0.0), band=True, quality=80):
    """A synthetic unwarped tactile image: gray coating with 0.7 mm black markers under red,
    green and blue light gradients, an indentation's shading, an encoder band of black bars
    along the left edge, blur, noise and JPEG. Returns (RGB uint8, true centres (col, row))."""
    height, width = 260, 450
    cols, rows = np.meshgrid(45.0 + PITCH_PX * np.arange(25), 10.0 + PITCH_PX * np.arange(16))
    centres = np.column_stack([cols.ravel(), rows.ravel()]) + shift
    centres += rng.uniform(-0.5, 0.5, centres.shape)
    centres += 2.0 * np.column_stack([np.sin(centres[:, 1] / 40), np.cos(centres[:, 0] / 55)])
    row, col = np.indices((height, width), dtype=float)
    ink = np.zeros((height, width))
    radius = 2.8
    for cx, cy in centres:
        x0, y0 = int(cx - radius - 2), int(cy - radius - 2)
        box = (slice(y0, y0 + 10), slice(x0, x0 + 10))
        dist = np.hypot(col[box] - cx, row[box] - cy)
        ink[box] = np.maximum(ink[box], np.clip(radius - dist + 0.5, 0, 1))
    if band:  # bars 0.8 mm x 3.5 mm, black where the code has a 1
        for k, bit in enumerate(rng.integers(0, 2, 41)):
            if bit:
                across = np.minimum(row - 6.4 * k + 0.5, 6.4 * (k + 1) - row + 0.5)
                along = np.minimum(col - 2 + 0.5, 30 - col + 0.5)
                ink = np.maximum(ink, np.clip(across, 0, 1) * np.clip(along, 0, 1))
    albedo = 0.8 - 0.73 * ink
    red = 40 + 200 * np.exp(-row / 120.0)
    blue = 30 + 210 * np.exp(-(height - row) / 110.0)
    green = 20 + 150 * np.exp(-col / 260.0)
    bump = 25.0 * np.exp(-((col - 300) ** 2 + (row - 130) ** 2) / (2 * 35.0**2))
    slope_y, slope_x = np.gradient(bump)
    light = np.stack(
        [red * (1 - 0.9 * slope_y), green * (1 - 0.9 * slope_x), blue * (1 + 0.9 * slope_y)], -1
    )
    image = cv2.GaussianBlur(albedo[..., None] * np.clip(light, 0, None), (0, 0), 0.7)
    image = np.clip(image + rng.normal(0, 2.0, image.shape), 0, 255).astype(np.uint8)
    ok, jpeg = cv2.imencode(".jpg", image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return cv2.imdecode(jpeg, cv2.IMREAD_COLOR)[..., ::-1].copy(), centres


def score_detection(found, centres):
    dist, nearest = cKDTree(centres).query(found)
    hit = dist < 2.0
    recall = len(np.unique(nearest[hit])) / len(centres)
    precision = hit.mean() if len(found) else 0.0
    return recall, precision, dist[hit]


def test_detection_under_uneven_light_shading_noise_and_jpeg():
    image, centres = render_tactile_image(np.random.default_rng(20))
    found = detect(image)
    assert found.shape[1] == 2 and found.dtype == np.float64
    recall, precision, error = score_detection(found, centres)
    assert recall >= 0.99
    assert precision >= 0.99
    assert np.sqrt(np.mean(error**2)) <= 0.1
    assert error.max() <= 0.2
    assert not (found[:, 0] < 32).any()  # no encoder bar taken for a marker
    assert np.allclose(detect(image.astype(np.float64) / 255.0), found)  # any scale


def test_detection_of_gray_images_and_within_a_mask():
    image, centres = render_tactile_image(np.random.default_rng(21), band=False)
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    recall, precision, error = score_detection(detect(gray), centres)
    assert recall >= 0.98 and precision >= 0.99 and error.max() <= 0.25
    mask = np.zeros(gray.shape, dtype=bool)
    mask[:, 206:] = True  # through a column of markers
    inside = detect(image, mask=mask)
    assert len(inside) > 0 and (inside[:, 0] > 209).all()  # cut markers are left out
    recall, precision, error = score_detection(inside, centres[centres[:, 0] > 210])
    assert recall >= 0.98 and precision >= 0.99 and error.max() <= 0.25
    assert len(detect(np.full((50, 60, 3), 128, np.uint8))) == 0


def test_detection_rejects_bad_images():
    with pytest.raises(ValueError, match="NaN or inf"):
        detect(np.full((20, 20), np.nan))
    with pytest.raises(ValueError, match="H x W x 3 or H x W"):
        detect(np.zeros((20, 20, 4), np.uint8))
    with pytest.raises(ValueError, match="mask shape"):
        detect(np.zeros((20, 20), np.uint8), mask=np.ones((10, 10), bool))


def test_detected_markers_track_a_roll():
    rng = np.random.default_rng(22)
    before, _ = render_tactile_image(rng)
    after, _ = render_tactile_image(np.random.default_rng(22), shift=(6.0, 0.0))
    result = track(detect(before), detect(after))
    moved = result.displacement_px[result.matched]
    assert result.matched.mean() > 0.9
    assert np.median(moved, axis=0) == pytest.approx([6.0, 0.0], abs=0.3)
