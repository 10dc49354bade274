"""Photometric calibration on a synthetic gel: known shading, markers and noise, depth back."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from trrg_bt.sensors.photometric.ball_press import ball_press
from trrg_bt.sensors.photometric.fitting import calibrate
from trrg_bt.sensors.photometric.marker_fill import marker_mask
from trrg_bt.sensors.photometric.model import FORMAT_VERSION, PhotometricModel

SHAPE = (120, 160)
MM_PER_PX = 0.04
BALL_RADIUS_MM = 1.5
# colour per unit slope of three lights 120 degrees apart (colour levels)
LIGHTS = np.array([[60.0, 0.0], [-30.0, 52.0], [-30.0, -52.0]])
MARKER_SPACING_PX = 12
MARKER_RADIUS_PX = 2.0


def marker_dots(shape=SHAPE, offset_px=(6, 6)) -> np.ndarray:
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    dr = (rows - offset_px[0]) % MARKER_SPACING_PX
    dc = (cols - offset_px[1]) % MARKER_SPACING_PX
    dr, dc = np.minimum(dr, MARKER_SPACING_PX - dr), np.minimum(dc, MARKER_SPACING_PX - dc)
    return dr**2 + dc**2 <= MARKER_RADIUS_PX**2


def render(slope_x, slope_y, rng, markers=True, noise=1.0, marker_offset_px=(6, 6)) -> np.ndarray:
    """colour = base(position) + gain(position) * LIGHTS @ slope + noise; markers black."""
    rows, cols = np.mgrid[0 : SHAPE[0], 0 : SHAPE[1]]
    x, y = cols / (SHAPE[1] - 1), rows / (SHAPE[0] - 1)
    base = np.stack([110 + 40 * x, 130 - 30 * y, 100 + 20 * x + 20 * y], axis=2)
    gain = (1 + 0.4 * x)[..., None]
    image = base + gain * (np.stack([slope_x, slope_y], axis=2) @ LIGHTS.T)
    image += rng.normal(0.0, noise, image.shape)
    if markers:
        image[marker_dots(offset_px=marker_offset_px)] = 15.0
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def presses(rng, count, markers=True):
    out = []
    for _ in range(count):
        center = (rng.uniform(30, SHAPE[1] - 30), rng.uniform(30, SHAPE[0] - 30))
        radius = rng.uniform(14, 20)
        press = ball_press(SHAPE, center, radius, BALL_RADIUS_MM, MM_PER_PX)
        out.append((render(press.slope_x, press.slope_y, rng, markers), center, radius, press))
    return out


@pytest.fixture(scope="module")
def sensor():
    rng = np.random.default_rng(1)
    background = render(np.zeros(SHAPE), np.zeros(SHAPE), rng)
    calibration = presses(rng, 16)
    model = calibrate(
        background,
        [frame for frame, *_ in calibration],
        [center for _, center, _, _ in calibration],
        [radius for *_, radius, _ in calibration],
        BALL_RADIUS_MM,
        MM_PER_PX,
    )
    return model, background, calibration, presses(rng, 4)


def depth_error_fraction(depth_mm, press) -> float:
    """RMS depth error inside the contact, over the cap's height."""
    rms_mm = np.sqrt(np.mean((depth_mm - press.depth_mm)[press.contact] ** 2))
    return float(rms_mm / press.depth_mm.max())


def test_ball_press_geometry():
    press = ball_press(SHAPE, (80.0, 60.0), 20.0, BALL_RADIUS_MM, MM_PER_PX)
    cap_mm = BALL_RADIUS_MM - np.sqrt(BALL_RADIUS_MM**2 - (20 * MM_PER_PX) ** 2)
    assert press.depth_mm[60, 80] == pytest.approx(cap_mm)
    assert press.contact.sum() == pytest.approx(np.pi * 20**2, rel=0.03)
    # slopes are the derivative of the depth per mm along columns and rows
    numeric = (press.depth_mm[60, 91] - press.depth_mm[60, 89]) / (2 * MM_PER_PX)
    assert press.slope_x[60, 90] == pytest.approx(numeric, rel=0.01)
    assert press.slope_x[60, 90] < 0 < press.slope_y[50, 80]


def test_depth_of_unseen_presses_with_their_contact_mask(sensor):
    model, background, _, unseen = sensor
    fractions = [
        depth_error_fraction(model.depth(frame, background, press.contact), press)
        for frame, _, _, press in unseen
    ]
    assert max(fractions) < 0.10
    assert np.mean(fractions) < 0.06


def test_depth_of_unseen_presses_with_the_colour_threshold(sensor):
    model, background, _, unseen = sensor
    for frame, _, _, press in unseen:
        contact = model.contact(frame, background)
        overlap = (contact & press.contact).sum() / (contact | press.contact).sum()
        assert overlap > 0.75
        assert depth_error_fraction(model.depth(frame, background), press) < 0.15


def test_depth_is_positive_into_the_gel_and_zero_far_away(sensor):
    model, background, _, unseen = sensor
    frame, _, _, press = unseen[0]
    depth_mm = model.depth(frame, background, press.contact)
    assert depth_mm[press.contact].mean() > 0.5 * press.depth_mm[press.contact].mean()
    rows, cols = np.nonzero(press.contact)
    assert np.all(depth_mm[: max(rows.min() - 20, 0)] == 0.0)


def test_gradients_follow_the_ball_and_vanish_outside(sensor):
    model, background, _, unseen = sensor
    frame, _, _, press = unseen[1]
    gx, gy = model.gradients(frame, background, press.contact)
    assert gx.shape == gy.shape == SHAPE
    assert np.all(gx[~press.contact] == 0.0) and np.all(gy[~press.contact] == 0.0)
    slope_error = np.hypot(gx - press.slope_x, gy - press.slope_y)[press.contact]
    assert np.sqrt(np.mean(slope_error**2)) < 0.08  # rim slopes reach ~0.7


def test_a_gel_as_its_background_reads_no_slope_anywhere(sensor):
    """The network, fitted on presses alone, reads some slope where nothing changed; what
    it reads there is taken off every slope, so a flat gel is flat (a pen at rest felt 2 deg
    tilted on one simulated roller before)."""
    model, background, _, _ = sensor
    everywhere = np.ones(SHAPE, dtype=bool)
    gx, gy = model.gradients(background, background, everywhere)
    assert np.all(gx == 0.0) and np.all(gy == 0.0)
    assert np.all(model.depth(background, background, everywhere) == 0.0)


def test_no_contact_gives_zero_depth(sensor):
    model, background, _, _ = sensor
    frame = render(np.zeros(SHAPE), np.zeros(SHAPE), np.random.default_rng(9))
    assert not model.contact(frame, background).any()
    assert np.all(model.depth(frame, background) == 0.0)


def test_markers_are_found_and_nothing_else():
    image = render(np.zeros(SHAPE), np.zeros(SHAPE), np.random.default_rng(2))
    found, dots = marker_mask(image), marker_dots()
    assert (found & dots).sum() / dots.sum() > 0.95
    near_a_dot = ndimage.binary_dilation(dots, structure=np.ones((3, 3), bool))
    assert (found & ~near_a_dot).sum() < 0.01 * (~near_a_dot).sum()


@pytest.mark.parametrize(
    ("markers", "offset_px"),
    [(False, (6, 6)), (True, (6, 6)), (True, (9, 4))],
    ids=["no-markers", "markers-at-rest", "markers-moved"],
)
def test_markers_do_not_spoil_the_depth(sensor, markers, offset_px):
    # the background has its markers at rest; in the frame they are gone, in place, or moved
    # (the gel stretched): each leaves the other's colour difference wrong unless both are filled
    model, background, _, unseen = sensor
    press = unseen[2][3]
    frame = render(press.slope_x, press.slope_y, np.random.default_rng(5), markers, 1.0, offset_px)
    assert depth_error_fraction(model.depth(frame, background, press.contact), press) < 0.06


def test_float_images_on_the_same_scale_give_the_same_depth(sensor):
    model, background, _, unseen = sensor
    frame, _, _, press = unseen[0]
    as_uint8 = model.depth(frame, background, press.contact)
    as_float = model.depth(frame.astype(np.float64), background.astype(np.float32), press.contact)
    np.testing.assert_allclose(as_float, as_uint8, atol=1e-6)


def test_calibration_is_deterministic(sensor):
    _, background, calibration, _ = sensor
    args = (
        background,
        [frame for frame, *_ in calibration[:4]],
        [center for _, center, _, _ in calibration[:4]],
        [radius for *_, radius, _ in calibration[:4]],
        BALL_RADIUS_MM,
        MM_PER_PX,
    )
    first, second = calibrate(*args, epochs=3), calibrate(*args, epochs=3)
    for a, b in zip(first.weights, second.weights, strict=True):
        np.testing.assert_array_equal(a, b)


def test_save_load_round_trip(sensor, tmp_path):
    model, background, _, unseen = sensor
    path = model.save(tmp_path / "gel")
    assert path.name == "gel.npz"
    loaded = PhotometricModel.load(path)
    assert loaded.image_shape == model.image_shape
    assert loaded.mm_per_px == model.mm_per_px
    assert loaded.contact_threshold == model.contact_threshold
    frame, _, _, _ = unseen[3]
    np.testing.assert_array_equal(loaded.depth(frame, background), model.depth(frame, background))


def test_load_rejects_another_format_version(sensor, tmp_path):
    model, *_ = sensor
    path = model.save(tmp_path / "gel.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["format_version"] = np.array(FORMAT_VERSION + 1)
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=f"of format {FORMAT_VERSION + 1}; this code reads"):
        PhotometricModel.load(path)


def test_load_rejects_files_that_are_not_models(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a photometric model file"):
        PhotometricModel.load(tmp_path / "other.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ValueError, match="not a readable .npz file"):
        PhotometricModel.load(tmp_path / "text.npz")
    with pytest.raises(FileNotFoundError, match="no photometric model file"):
        PhotometricModel.load(tmp_path / "missing.npz")


def test_load_rejects_a_truncated_model(sensor, tmp_path):
    model, *_ = sensor
    path = model.save(tmp_path / "gel.npz")
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files if key != "mm_per_px"}
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="lacks mm_per_px"):
        PhotometricModel.load(path)


def calibration_args(sensor, **changes):
    _, background, calibration, _ = sensor
    args = dict(
        background=background,
        frames=[frame for frame, *_ in calibration[:3]],
        centers_px=[center for _, center, _, _ in calibration[:3]],
        radii_px=[radius for *_, radius, _ in calibration[:3]],
        ball_radius_mm=BALL_RADIUS_MM,
        mm_per_px=MM_PER_PX,
        epochs=1,
    )
    args.update(changes)
    return args


def test_contact_radius_larger_than_the_ball_is_rejected(sensor):
    radii = [14.0, 40.0, 15.0]  # 40 px = 1.6 mm > 1.5 mm ball
    with pytest.raises(ValueError, match=r"press 1: contact radius 40 px = 1.600 mm must be"):
        calibrate(**calibration_args(sensor, radii_px=radii))


def test_counts_that_disagree_are_rejected(sensor):
    with pytest.raises(ValueError, match="one \\(col, row\\) centre and one radius per frame"):
        calibrate(**calibration_args(sensor, radii_px=[15.0, 16.0]))
    with pytest.raises(ValueError, match="at least one press frame"):
        calibrate(**calibration_args(sensor, frames=[], centers_px=[], radii_px=[]))


def test_non_positive_scale_is_rejected(sensor):
    with pytest.raises(ValueError, match="mm_per_px must be > 0"):
        calibrate(**calibration_args(sensor, mm_per_px=0.0))


def test_contact_outside_the_image_is_rejected(sensor):
    centers = [(80.0, 60.0), (500.0, 60.0), (80.0, 60.0)]
    with pytest.raises(ValueError, match="press 1: the contact circle .* has no marker-free pixel"):
        calibrate(**calibration_args(sensor, centers_px=centers))


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros(SHAPE, np.uint8), r"background must be an \(H, W, 3\) colour image"),
        (np.zeros((*SHAPE, 4), np.uint8), r"got shape \(120, 160, 4\)"),
        (np.zeros((*SHAPE, 3), np.int32), "must be uint8 or float"),
        (np.zeros((*SHAPE, 3), bool), "must be uint8 or float"),
        (np.full((*SHAPE, 3), np.nan), "non-finite"),
    ],
)
def test_bad_background_images_are_rejected(sensor, image, message):
    with pytest.raises(ValueError, match=message):
        calibrate(**calibration_args(sensor, background=image))


def test_frame_of_another_shape_is_rejected_in_calibration(sensor):
    frames = calibration_args(sensor)["frames"]
    frames[2] = frames[2][:-1]
    with pytest.raises(ValueError, match=r"frames\[2\] has shape \(119, 160, 3\)"):
        calibrate(**calibration_args(sensor, frames=frames))


def test_measuring_another_image_size_is_rejected(sensor):
    model, background, _, unseen = sensor
    frame = unseen[0][0]
    with pytest.raises(ValueError, match=r"frame is 100x160 px \(rows x cols\) but the model"):
        model.depth(frame[:100], background)
    with pytest.raises(ValueError, match="background is 120x150 px"):
        model.depth(frame, background[:, :150])
    with pytest.raises(ValueError, match=r"contact_mask shape \(10, 10\) does not match"):
        model.depth(frame, background, np.ones((10, 10), bool))


def test_a_press_too_shallow_for_the_threshold_is_seeded_from_the_wide_change(sensor):
    """A broad, gentle press (a 12 mm ball, rim slopes 0.1) changes no pixel by the colour
    threshold, but its change averaged over a wide box stands out: it has a depth."""
    model, background, _, _ = sensor
    press = ball_press(SHAPE, (64.0, 60.0), 30.0, 12.0, MM_PER_PX)
    frame = render(press.slope_x, press.slope_y, np.random.default_rng(5))
    assert not model.contact(frame, background).any()  # the threshold alone sees nothing
    depth_mm = model.depth(frame, background)
    assert depth_mm[press.contact].mean() > 0.5 * press.depth_mm[press.contact].mean()
    assert np.all(depth_mm[~press.contact] < 0.5 * press.depth_mm.max())
    # the pipeline asks for the seed apart, after the markers
    _, window = model.depth_and_window(frame, background, shallow=False)
    assert window is None
    seeded_mm, window = model.shallow_depth_and_window(frame, background)
    assert window is not None
    np.testing.assert_array_equal(seeded_mm, depth_mm)


def test_the_seed_threshold_is_calibrated_and_saved(sensor, tmp_path):
    model, *_ = sensor
    assert model.seed_threshold >= 2.5  # the floor: never below a good camera's noise
    loaded = PhotometricModel.load(model.save(tmp_path / "gel.npz"))
    assert loaded.seed_threshold == model.seed_threshold


def test_a_speck_far_from_the_contact_does_not_spread_into_its_depth(sensor):
    """Parts of a contact more than two integration margins apart are integrated apart: a
    small part whose slopes do not close (a dot a pixel off its reference) leaves the
    press's depth as it was and nothing between them."""
    model, background, _, _ = sensor
    press = ball_press(SHAPE, (45.0, 40.0), 16.0, BALL_RADIUS_MM, MM_PER_PX)
    speck = np.zeros(SHAPE, bool)
    speck[100:105, 140:145] = True
    slope_x = press.slope_x + np.where(speck, 0.6, 0.0)  # one-sided: it has no way back down
    frame = render(slope_x, press.slope_y, np.random.default_rng(4))
    alone = model.depth(frame, background, press.contact)
    with_speck = model.depth(frame, background, press.contact | speck)
    np.testing.assert_allclose(with_speck[press.contact], alone[press.contact], atol=1e-6)
    assert np.all(with_speck[:, 80:120][:60] == 0.0)  # between them, outside both windows
    assert with_speck[speck].max() > 0.0  # the speck keeps its own (wrong) depth
