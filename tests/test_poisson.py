"""The Poisson integrator: analytic surfaces come back at the right scale and shape."""

from __future__ import annotations

import numpy as np
import pytest

from trrg_bt.sensors.poisson import integrate


def sphere_cap(shape, center, contact_radius, sphere_radius):
    """Height (pixel units) and its analytic gradients at pixel centres; 0 outside the cap."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    dx, dy = cols - center[0], rows - center[1]
    r2 = dx**2 + dy**2
    inside = r2 < contact_radius**2
    height = np.sqrt(np.where(inside, sphere_radius**2 - r2, 1.0))
    z = np.where(inside, height - np.sqrt(sphere_radius**2 - contact_radius**2), 0.0)
    return z, np.where(inside, -dx / height, 0.0), np.where(inside, -dy / height, 0.0)


def paraboloid_cap(shape, center, radius, peak):
    """z = peak (1 - r^2 / radius^2) inside the radius, 0 outside."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    dx, dy = cols - center[0], rows - center[1]
    inside = dx**2 + dy**2 < radius**2
    z = np.where(inside, peak * (1 - (dx**2 + dy**2) / radius**2), 0.0)
    scale = -2 * peak / radius**2
    return z, np.where(inside, scale * dx, 0.0), np.where(inside, scale * dy, 0.0)


def errors(estimate, truth):
    """(RMS error inside the support, max error anywhere), both over the peak height."""
    peak = truth.max()
    inside = truth > 0
    rms = np.sqrt(np.mean((estimate - truth)[inside] ** 2)) / peak
    return rms, np.abs(estimate - truth).max() / peak


@pytest.mark.parametrize("pad", [True, False])
@pytest.mark.parametrize(
    "shape",
    [(280, 450), (281, 451), (480, 640), (97, 131), (131, 97)],
    ids=["280x450", "281x451-odd", "480x640", "97x131-odd", "131x97-tall"],
)
def test_sphere_cap_comes_back_at_true_scale(shape, pad):
    radius = 0.3 * min(shape)
    z, gx, gy = sphere_cap(
        shape, (0.43 * shape[1] + 0.3, 0.52 * shape[0] + 0.1), radius, 1.4 * radius
    )
    estimate = integrate(gx, gy, pad=pad)
    assert estimate.shape == shape and estimate.dtype == np.float64
    rms, worst = errors(estimate, z)
    assert rms < 0.01  # of the cap height
    assert worst < 0.02  # only the sampled kink at the rim comes close
    # a solver with mismatched eigenvalues or divergence gets the scale wrong, not the shape
    scale = np.sum(estimate * z) / np.sum(z * z)
    assert scale == pytest.approx(1.0, abs=0.01)
    centre = (int(0.52 * shape[0] + 0.1), int(0.43 * shape[1] + 0.3))
    assert estimate[centre] == pytest.approx(z[centre], rel=0.01)


def test_steep_ball_press_like_the_real_sensor():
    # 2 mm ball at 0.0295 mm/px, contact radius 1.8 mm: rim slope about 2
    z, gx, gy = sphere_cap((480, 640), (300.0, 220.0), 1.8 / 0.0295, 2.0 / 0.0295)
    rms, worst = errors(integrate(gx, gy), z)
    assert rms < 0.01
    assert worst < 0.02


@pytest.mark.parametrize("shape", [(120, 160), (75, 203)])
def test_paraboloid_cap(shape):
    z, gx, gy = paraboloid_cap(
        shape, (shape[1] / 2 - 3.2, shape[0] / 2 + 1.7), 0.35 * min(shape), 5.0
    )
    rms, worst = errors(integrate(gx, gy), z)
    assert rms < 0.01
    assert worst < 0.03


def test_a_surface_zero_on_the_border_is_recovered_exactly_unpadded():
    # z = x (W-1-x) y (H-1-y): the edge-averaged scheme is exact for it, so this checks the
    # divergence, the eigenvalues and the transform normalisation to rounding error
    height_px, width_px = 61, 94
    rows, cols = np.mgrid[0:height_px, 0:width_px].astype(float)
    qx, qy = cols * (width_px - 1 - cols), rows * (height_px - 1 - rows)
    z = 1e-4 * qx * qy
    gx = 1e-4 * (width_px - 1 - 2 * cols) * qy
    gy = 1e-4 * qx * (height_px - 1 - 2 * rows)
    estimate = integrate(gx, gy, pad=False)
    np.testing.assert_allclose(estimate, z, atol=1e-9 * z.max())


def test_smooth_surface_is_second_order_accurate():
    # the gradients vary along their own axis here, so a divergence that is off by half a
    # pixel (backward differences of centre-sampled gradients) shows: it errs by ~2.5e-2
    height_px, width_px = 61, 94
    rows, cols = np.mgrid[0:height_px, 0:width_px].astype(float)
    kx, ky = 2 * np.pi / (width_px - 1), np.pi / (height_px - 1)
    z = np.sin(kx * cols) * np.sin(ky * rows)
    gx = kx * np.cos(kx * cols) * np.sin(ky * rows)
    gy = ky * np.sin(kx * cols) * np.cos(ky * rows)
    assert np.abs(integrate(gx, gy, pad=False) - z).max() < 1e-3


def test_cap_is_not_shifted():
    shape = (280, 450)
    z, gx, gy = sphere_cap(shape, (193.8, 145.7), 84.0, 117.6)
    estimate = integrate(gx, gy)
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    for coordinate in (rows, cols):
        shift_px = np.sum(estimate * coordinate) / estimate.sum() - np.sum(z * coordinate) / z.sum()
        assert abs(shift_px) < 0.1


def test_unpadded_border_is_exactly_zero():
    rng = np.random.default_rng(3)
    gx, gy = rng.normal(size=(2, 50, 77))
    estimate = integrate(gx, gy, pad=False)
    for edge in (estimate[0], estimate[-1], estimate[:, 0], estimate[:, -1]):
        assert np.all(edge == 0.0)


def test_padding_changes_nothing_for_a_contact_inside_the_image():
    z, gx, gy = sphere_cap((201, 303), (140.0, 95.0), 40.0, 60.0)
    padded, unpadded = integrate(gx, gy, pad=True), integrate(gx, gy, pad=False)
    assert np.abs(padded - unpadded).max() < 1e-3 * z.max()


def test_gradients_outside_the_mask_are_ignored():
    z, gx, gy = sphere_cap((120, 160), (80.3, 58.6), 40.0, 60.0)
    rng = np.random.default_rng(0)
    noisy_x = np.where(z > 0, gx, rng.normal(0, 5, gx.shape))
    noisy_y = np.where(z > 0, gy, rng.normal(0, 5, gy.shape))
    masked = integrate(noisy_x, noisy_y, mask=z > 0)
    np.testing.assert_allclose(masked, integrate(gx, gy), atol=1e-12)
    assert errors(masked, z)[0] < 0.01


def test_flat_field_gives_flat_zero():
    assert np.all(integrate(np.zeros((40, 60)), np.zeros((40, 60))) == 0.0)


def test_mismatched_shapes_are_rejected():
    with pytest.raises(ValueError, match=r"one shape, got \(10, 12\) and \(12, 10\)"):
        integrate(np.zeros((10, 12)), np.zeros((12, 10)))


def test_mask_of_the_wrong_shape_is_rejected():
    with pytest.raises(ValueError, match="mask shape"):
        integrate(np.zeros((10, 12)), np.zeros((10, 12)), mask=np.ones((12, 10), bool))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_gradients_are_rejected_with_their_place(bad):
    gy = np.zeros((10, 12))
    gy[3, 7] = bad
    with pytest.raises(ValueError, match=r"gy has non-finite values \(first at row 3, col 7\)"):
        integrate(np.zeros((10, 12)), gy)


@pytest.mark.parametrize("shape", [(10,), (2, 10), (10, 12, 3)])
def test_non_images_are_rejected(shape):
    with pytest.raises(ValueError, match="gx must be a 2-D image of at least 3x3"):
        integrate(np.zeros(shape), np.zeros(shape))
