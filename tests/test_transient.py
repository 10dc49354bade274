"""The shear-transient detector: jumps show, steady shear and slow ramps do not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trrg_bt.sensors.transient import ShearTransientDetector, shear_transient_series

FRAME_S = 1.0 / 30.0


def frame_times(duration_s: float) -> np.ndarray:
    return np.arange(round(duration_s / FRAME_S)) * FRAME_S


def test_constant_shear_gives_zero():
    times = frame_times(2.0)
    out = shear_transient_series(times, np.tile([0.3, -1.2], (len(times), 1)))
    assert np.all(out == 0.0)


def test_step_peaks_at_the_predicted_value_and_decays():
    times = frame_times(3.0)
    step_n = 2.0
    shear = np.where(times >= 1.0 - 1e-9, step_n, 0.0)
    out = shear_transient_series(times, shear)
    k = int(np.argmax(out))
    assert times[k] == pytest.approx(1.0)  # causal: no response before the step
    assert np.all(out[:k] == 0.0)
    fast = 1 - math.exp(-FRAME_S / 0.03)
    slow = 1 - math.exp(-FRAME_S / 0.5)
    assert out[k] == pytest.approx(step_n / FRAME_S * (fast - slow))
    assert out[-1] < 0.05 * out[k]


def test_a_drop_is_as_much_a_transient_as_a_rise():
    times = frame_times(2.0)
    rise = shear_transient_series(times, np.where(times >= 1.0 - 1e-9, 2.0, 0.0))
    drop = shear_transient_series(times, np.where(times >= 1.0 - 1e-9, 0.0, 2.0))
    assert drop.max() == pytest.approx(rise.max())


def test_slow_ramp_stays_small_and_fades():
    times = frame_times(6.0)
    shear = 2.0 * times  # 2 N/s: pressing harder, steadily
    out = shear_transient_series(times, shear)
    assert out.max() <= 2.0 + 1e-9
    assert out[-1] < 0.01


def test_card_separation_jump_stands_out_of_noise():
    rng = np.random.default_rng(0)
    times = frame_times(3.0)
    shear = np.where(times >= 1.5 - 1e-9, 5.0, 1.0) + rng.normal(0.0, 0.01, len(times))
    out = shear_transient_series(times, shear)
    before = out[times < 1.5 - 1e-9]
    assert before.max() < 2.0
    assert out.max() > 50.0 * before.max()


def test_direction_change_at_constant_magnitude_is_no_transient():
    times = frame_times(1.0)
    angles = np.linspace(0, math.pi, len(times))
    shear = np.stack([np.cos(angles), np.sin(angles)], axis=1) * 3.0
    assert shear_transient_series(times, shear).max() < 1e-9


def test_uneven_frame_spacing_gives_similar_peaks():
    # frames dropped by latest-frame semantics: the filter uses the real dt
    regular = frame_times(2.0)
    uneven = np.delete(regular, np.arange(1, len(regular), 3))
    peaks = [
        shear_transient_series(t, np.where(t >= 1.0 - 1e-9, 2.0, 0.0)).max()
        for t in (regular, uneven)
    ]
    assert peaks[1] == pytest.approx(peaks[0], rel=0.5)


def test_update_matches_series_and_reset_forgets():
    times = frame_times(1.0)
    shear = np.sin(times * 7.0)
    detector = ShearTransientDetector()
    online = [detector.update(t, (s, 0.0)) for t, s in zip(times, shear, strict=True)]
    np.testing.assert_allclose(online, shear_transient_series(times, shear))
    detector.reset()
    assert detector.update(10.0, (5.0, 0.0)) == 0.0


def test_rejects_time_going_backwards_and_bad_constants():
    detector = ShearTransientDetector()
    detector.update(1.0, (0.0, 0.0))
    with pytest.raises(ValueError, match="time order"):
        detector.update(1.0, (1.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        detector.update(2.0, (math.nan, 0.0))
    with pytest.raises(ValueError, match="fast_time_constant_s"):
        ShearTransientDetector(fast_time_constant_s=1.0, baseline_time_constant_s=0.5)
