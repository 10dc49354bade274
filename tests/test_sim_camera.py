"""The simulated tactile camera: timing, the flat gel, contact, determinism, the encoder band."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trrg_bt.drivers.sim.harness import grasp, make_sim, move_by
from trrg_bt.drivers.sim.scenes import DECK_APPROACH_M
from trrg_bt.drivers.sim.tactile.camera import MAX_DEPTH_M, SimTactileCamera, shared_renderer
from trrg_bt.hal.tick_loop import tick


def sim_with_cameras(scene: str = "pen", seed: int = 0):
    backend = make_sim(scene, seed)
    backend.enable_tactile_cameras()
    return backend


@pytest.fixture(scope="module")
def pen_grasped():
    backend = sim_with_cameras("pen", 0)
    grasp(backend, 5.0)
    tick(backend, 0.05)
    return backend


def reference(capture, finger: str = "A", jpeg_quality=80) -> np.ndarray:
    """The renderer's noiseless flat-gel frame at the capture's true roller angle."""
    renderer = shared_renderer(finger)
    return renderer.render(None, None, -capture.roller_angle_rad, None, jpeg_quality)


def mean_abs_diff(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    diff = np.abs(a.astype(np.int16) - b.astype(np.int16)).mean(axis=-1)
    return float(diff[mask].mean() if mask is not None else diff.mean())


def test_both_cameras_are_devices_and_frames_arrive_at_30_hz_after_the_latency():
    backend = sim_with_cameras("pen", 3)
    cameras = backend.devices.cameras
    assert set(cameras) == {"A", "B"}
    assert all(isinstance(c, SimTactileCamera) for c in cameras.values())
    latency = backend.config.cameras.latency_s
    assert 0.015 <= latency <= 0.025
    assert cameras["A"].latest() is None  # nothing captured + delivered yet
    seen = {"A": [], "B": []}

    def sample(b):
        now = b.clock.now_s()
        for name, camera in b.devices.cameras.items():
            frame = camera.latest()
            if frame is None:
                continue
            assert frame.capture_time_s + latency <= now + 1e-9
            # the newest frame due: the next one is not due yet
            assert frame.capture_time_s + 1 / 30 + latency > now - 1e-9
            assert frame.image.shape == (480, 640, 3) and frame.image.dtype == np.uint8
            if not seen[name] or seen[name][-1].sequence != frame.sequence:
                seen[name].append(frame)

    tick(backend, 0.5, each=sample)
    for frames in seen.values():
        sequences = [f.sequence for f in frames]
        assert sequences == list(range(sequences[0], sequences[0] + len(sequences)))
        assert len(frames) >= 14
        gaps = np.diff([f.capture_time_s for f in frames])
        assert gaps == pytest.approx(1 / 30)


def test_with_nothing_touching_a_frame_is_the_reference_at_the_true_roller_angle():
    backend = sim_with_cameras("pen", 0)
    backend.devices.hand.read()
    backend.devices.hand.A.command_roller_velocity(3.0)
    tick(backend, 0.3)
    camera = backend.devices.cameras["A"]
    frame = camera.latest()
    capture = next(c for c in camera.truth if c.sequence == frame.sequence)
    assert capture.depth_m is None and capture.shear_m is None and capture.normal_force_n == 0
    true_angle, motor_angle = backend.roller_angles_at("A", capture.capture_time_s)
    assert capture.roller_angle_rad == pytest.approx(true_angle)
    assert capture.motor_angle_rad == pytest.approx(motor_angle)
    # the HAL reads the motor now, a latency (and the backlash) ahead of the image
    hal_angle = backend.devices.hand.read().fingers["A"].roller_angle_rad
    assert hal_angle - capture.roller_angle_rad > 2.0 * backend.config.cameras.latency_s
    assert mean_abs_diff(frame.image, reference(capture)) < 2.5  # noise + JPEG only
    assert np.array_equal(frame.image, camera.render(capture))


def test_pressing_the_pen_indents_the_gel_where_the_contact_is(pen_grasped):
    backend = pen_grasped
    for name, camera in backend.devices.cameras.items():
        optics = shared_renderer(name).optics
        frame = camera.latest()
        capture = next(c for c in camera.truth if c.sequence == frame.sequence)
        assert capture.normal_force_n == pytest.approx(5.0, rel=0.05)
        assert 1e-4 <= capture.max_depth_m <= 3e-3, name
        assert capture.max_depth_m <= MAX_DEPTH_M
        # the footprint: a strip along the pen (the pen lies along the rolling axis)
        rows, cols = np.nonzero(capture.depth_m > 0.2 * capture.max_depth_m)
        assert np.ptp(rows) > 3 * np.ptp(cols), name
        # the image changes there, and hardly elsewhere
        u, v = optics.patch_grid(*capture.depth_m.shape)
        gu, gv = np.meshgrid(u, v, indexing="ij")
        deep = capture.depth_m > 0.5 * capture.max_depth_m
        pixels, visible = optics.project_surface(gu[deep], gv[deep])
        px = np.round(pixels[visible]).astype(int)
        near = np.zeros((480, 640), bool)
        for dx in (-2, 0, 2):
            for dy in (-2, 0, 2):
                near[np.clip(px[:, 1] + dy, 0, 479), np.clip(px[:, 0] + dx, 0, 639)] = True
        patch = optics.patch_mask()
        flat = reference(capture, name)
        contact_diff = mean_abs_diff(frame.image, flat, near & patch)
        other = patch & ~near
        # far from the contact: away from the strip by a quarter of the patch
        far_v = np.abs(optics.pixel_surface_map.v_rad) > math.radians(25)
        other_diff = mean_abs_diff(frame.image, flat, other & far_v)
        assert contact_diff > 3 * other_diff and contact_diff > 5.0, (contact_diff, other_diff)


def test_shear_follows_the_tangential_force(pen_grasped):
    for camera in pen_grasped.devices.cameras.values():
        capture = camera.truth[-1]
        f_u, f_v = capture.tangential_force_n
        if capture.shear_m is None:
            assert math.hypot(f_u, f_v) < 1e-3
            continue
        peak = capture.shear_m.reshape(-1, 2)[np.argmax(np.hypot(*capture.shear_m.T).T)]
        assert np.sign(peak[0]) == np.sign(f_u) or abs(f_u) < 1e-6
        assert np.hypot(*peak) == pytest.approx(math.hypot(f_u, f_v) / 6.7e3, rel=1e-3)


def test_same_seed_gives_identical_frames():
    images = []
    for _ in range(2):
        backend = sim_with_cameras("pen", 5)
        grasp(backend, 4.0, settle_s=0.4)
        images.append([backend.devices.cameras[f].latest().image for f in "AB"])
    for a, b in zip(*images, strict=True):
        assert np.array_equal(a, b)
    assert not np.array_equal(images[0][0], images[0][1])  # own noise per finger


def test_rolling_moves_the_encoder_band():
    backend = sim_with_cameras("pen", 0)
    camera = backend.devices.cameras["B"]
    tick(backend, 0.1)
    before = camera.latest()
    backend.devices.hand.read()
    backend.devices.hand.B.command_roller_angle(0.15)
    tick(backend, 0.3)
    after = camera.latest()
    capture = next(c for c in camera.truth if c.sequence == after.sequence)
    assert capture.roller_angle_rad == pytest.approx(0.15, abs=0.01)
    optics = shared_renderer("B").optics
    band = optics.encoder_mask()
    assert mean_abs_diff(before.image, after.image, band) > 15.0
    assert mean_abs_diff(after.image, reference(capture, "B"), band) < 3.0


def test_the_coarse_to_fine_ray_cast_finds_what_casting_every_ray_finds(pen_grasped):
    backend = pen_grasped
    model, data = backend.model, backend.data
    for name, camera in backend.devices.cameras.items():
        ids = backend.scene.fingers[name]
        origin = np.array(data.site_xpos[ids.stator_site])
        rotation = data.site_xmat[ids.stator_site].reshape(3, 3).copy()
        n_u, n_v = camera._rays.shape
        full_gap, full_hit = camera._cast(
            model, data, origin, rotation, ids.roller_body, np.arange(n_u), np.arange(n_v)
        )
        press = camera.truth[-1].normal_force_n / backend.config.hand.gel_normal_stiffness_n_m
        gap, hit = camera._gaps(model, data, origin, rotation, ids.roller_body, [], press)
        near = full_hit & (full_gap < full_gap.min() + press + 0.0005)
        assert near.sum() > 20
        assert np.array_equal(hit[near], full_hit[near])
        assert np.allclose(gap[near], full_gap[near])


def test_a_pinched_cable_is_seen_by_both_cameras_along_the_patch():
    """MuJoCo's ray casts miss flexes; the camera casts the cable's capsules itself: the
    pinched cable indents both gels in a line around the roller (the rollers feed along
    it), narrow along the roller's axis."""
    backend = sim_with_cameras("cable", 0)
    grasp(backend, 3.0, settle_s=0.4)
    for finger in ("A", "B"):
        capture = backend.devices.cameras[finger].truth[-1]
        assert capture.normal_force_n > 1.0
        assert capture.depth_m is not None and capture.max_depth_m > 1e-4
        indented_u, indented_v = np.nonzero(capture.depth_m > 0.2 * capture.max_depth_m)
        assert np.ptp(indented_v) > 3 * np.ptp(indented_u)  # a line around, not along


def test_the_pinched_deck_edge_is_seen_by_both_cameras_mid_patch():
    """With the cards' edge pinched, each roller touches the deck mid-patch (v ~ 0): both
    cameras see the indentation and a force; a finger in free air sees a flat gel."""
    backend = sim_with_cameras("card_deck", 0)
    tick(backend, 0.1)
    assert all(backend.devices.cameras[f].truth[-1].depth_m is None for f in ("A", "B"))
    move_by(backend, (DECK_APPROACH_M, 0.0, 0.0), speed_m_s=0.05)
    grasp(backend, 4.0, settle_s=0.3)
    for finger in ("A", "B"):
        capture = backend.devices.cameras[finger].truth[-1]
        assert capture.normal_force_n > 1.0
        assert capture.depth_m is not None and capture.max_depth_m > 1e-4
        n_u, n_v = capture.depth_m.shape
        deepest_v = np.unravel_index(capture.depth_m.argmax(), capture.depth_m.shape)[1]
        assert abs(deepest_v - (n_v - 1) / 2) < 0.15 * n_v  # within ~7 deg of mid-patch
