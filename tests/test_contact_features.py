"""Contact, shear and force features against analytic depth maps and displacement fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trrg_bt.sensors.contact import contact_features
from trrg_bt.sensors.forces import GelStiffness, fit_through_origin
from trrg_bt.sensors.shear import shear_features

PX_PER_MM = 8.0


def cap_depth(shape, center_px, radius_mm, press_mm) -> np.ndarray:
    """A ball of radius_mm pressed press_mm deep at center_px (col, row)."""
    rows, cols = np.indices(shape, dtype=float)
    r2 = ((cols - center_px[0]) ** 2 + (rows - center_px[1]) ** 2) / PX_PER_MM**2
    return np.clip(np.sqrt(np.clip(radius_mm**2 - r2, 0, None)) - (radius_mm - press_mm), 0, None)


def test_a_ball_press_gives_its_centre_area_and_round_axes():
    depth = cap_depth((250, 450), (210.3, 120.7), 4.0, 0.8)
    found = contact_features(depth, PX_PER_MM, contact_depth_mm=0.0)
    contact_radius_mm = math.sqrt(4.0**2 - 3.2**2)  # 2.4 mm
    assert found.found
    assert found.centroid_px == pytest.approx((210.3, 120.7), abs=0.05)
    assert found.area_mm2 == pytest.approx(math.pi * contact_radius_mm**2, rel=0.03)
    assert found.peak_depth_mm == pytest.approx(0.8, abs=0.01)
    major, minor = found.axis_lengths_mm
    assert major == pytest.approx(minor, rel=0.03)
    assert major == pytest.approx(2 * contact_radius_mm, rel=0.03)  # a disc's 4 sqrt(r^2/4)


def test_a_pen_lying_across_the_patch_gives_its_long_axis():
    """A cylinder indenting along a line 30 deg off the columns: PCA finds that line."""
    rows, cols = np.indices((250, 450), dtype=float)
    angle = math.radians(30.0)
    across = (-(cols - 225) * math.sin(angle) + (rows - 125) * math.cos(angle)) / PX_PER_MM
    along = ((cols - 225) * math.cos(angle) + (rows - 125) * math.sin(angle)) / PX_PER_MM
    depth = np.clip(0.5 - across**2 / 4.0, 0, None) * (np.abs(along) < 15.0)
    found = contact_features(depth, PX_PER_MM)
    major = found.axes[0]
    assert abs(major @ np.array([math.cos(angle), math.sin(angle)])) == pytest.approx(1, abs=1e-3)
    assert found.axis_lengths_mm[0] > 5 * found.axis_lengths_mm[1]
    assert major[0] > 0  # the sign is fixed: towards +col


def test_no_contact_and_specks_below_the_area_are_not_contacts():
    depth = np.zeros((100, 100))
    depth[50, 50] = 0.3  # one pixel: 0.016 mm^2
    found = contact_features(depth, PX_PER_MM)
    assert not found.found and not found.mask.any() and found.area_mm2 == 0.0


def test_bad_depth_maps_are_rejected():
    with pytest.raises(ValueError, match="finite 2-D"):
        contact_features(np.full((4, 4), np.nan), PX_PER_MM)
    with pytest.raises(ValueError, match="finite 2-D"):
        contact_features(np.zeros((4, 4, 3)), PX_PER_MM)
    with pytest.raises(ValueError, match="px_per_mm"):
        contact_features(np.zeros((4, 4)), 0.0)


def grid(n_cols=20, n_rows=12, pitch_px=16.0) -> np.ndarray:
    c, r = np.meshgrid(np.arange(n_cols) * pitch_px + 20, np.arange(n_rows) * pitch_px + 20)
    return np.stack([c.ravel(), r.ravel()], axis=1)


def test_a_uniform_shift_is_the_mean_shear_with_rows_towards_minus_v():
    reference = grid()
    displacement = np.tile([1.6, 0.8], (len(reference), 1))  # px: +col, +row
    found = shear_features(reference, displacement, PX_PER_MM)
    assert found.shear_mm == pytest.approx((0.2, -0.1))
    assert found.moment_mm2 == pytest.approx(0.0, abs=1e-12)
    assert found.markers_used == len(reference)


def test_a_twist_about_the_contact_gives_its_moment_and_no_mean_shear():
    reference = grid()
    centre = reference.mean(axis=0)
    turn = 0.01  # rad, counter-clockwise in (x, y) = (col, -row)
    r = (reference - centre) * np.array([1.0, -1.0])
    d_xy = turn * np.stack([-r[:, 1], r[:, 0]], axis=1)
    displacement = d_xy * np.array([1.0, -1.0])
    found = shear_features(reference, displacement, PX_PER_MM, centroid_px=tuple(centre))
    r_mm2 = np.mean(np.sum(r**2, axis=1)) / PX_PER_MM**2
    assert found.shear_mm == pytest.approx((0.0, 0.0), abs=1e-12)
    assert found.moment_mm2 == pytest.approx(turn * r_mm2, rel=1e-9)


def test_only_markers_near_the_contact_carry_its_load():
    reference = grid()
    mask = np.zeros((300, 400), bool)
    mask[40:70, 40:70] = True  # around markers at cols/rows 52, 68
    displacement = np.zeros_like(reference)
    near = (np.abs(reference - 55) < 40).all(axis=1)
    displacement[near] = [2.0, 0.0]
    displacement[~near] = [0.0, 5.0]  # far-away markers (noise, another load) are ignored
    found = shear_features(reference, displacement, PX_PER_MM, mask)
    assert 0 < found.markers_used < near.sum() + 1
    assert found.shear_mm == pytest.approx((0.25, 0.0))


def test_gel_stiffness_turns_millimetres_into_newtons_and_round_trips(tmp_path):
    stiffness = GelStiffness(normal_n_per_mm=15.0, shear_n_per_mm=6.7)
    assert stiffness.normal_force_n(0.2) == pytest.approx(3.0)
    assert stiffness.normal_force_n(-0.1) == 0.0
    assert stiffness.shear_n((0.1, -0.2)) == pytest.approx((0.67, -1.34))
    assert stiffness.torsion_n_m(10.0) == pytest.approx(0.067)
    stiffness.save(tmp_path / "s.json")
    assert GelStiffness.load(tmp_path / "s.json") == stiffness
    (tmp_path / "old.json").write_text('{"format": 0}')
    with pytest.raises(ValueError, match="format 0"):
        GelStiffness.load(tmp_path / "old.json")
    with pytest.raises(ValueError, match="shear_n_per_mm"):
        GelStiffness(1.0, 0.0)


def test_stiffness_fits_a_slope_through_the_origin():
    x = np.array([0.1, 0.2, 0.4])
    assert fit_through_origin(x, 15.0 * x, "k") == pytest.approx(15.0)
    with pytest.raises(ValueError, match="2 paired samples"):
        fit_through_origin(np.array([0.1]), np.array([1.0]), "k")
    with pytest.raises(ValueError, match="non-positive"):
        fit_through_origin(x, -x, "k")


def test_the_centroid_follows_the_contact_core_not_a_tilt_of_its_rim():
    """Slopes read a little off integrate to a tilt: a shallow shelf on one side of the
    press. The centroid stays on the ball; depth-weighted over the whole map it would
    move ~0.9 mm towards the shelf."""
    depth = cap_depth((250, 450), (210.0, 120.0), 4.0, 0.8)
    rows, cols = np.indices(depth.shape, dtype=float)
    shelf = (cols > 210) & (cols < 260) & (np.abs(rows - 120) < 25)
    depth = np.where(shelf, np.maximum(depth, 0.15), depth)
    found = contact_features(depth, PX_PER_MM)
    assert found.centroid_px == pytest.approx((210.0, 120.0), abs=0.5)  # 0.06 mm
    weights = depth * found.mask
    whole = (cols * weights).sum() / weights.sum()
    assert whole - 210.0 > 5.0  # what the whole depth gives
