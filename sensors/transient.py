"""Shear-transient detection: how suddenly a roller's shear magnitude is changing, in N/s.

A card stack separating, an object starting to slip or being knocked shows as a jump
in shear; slow changes (pressing harder, a steady drag) should not. Shared by the mock
tactile sensor and the real perception pipeline; pure numpy, causal, one sample per
camera frame.

The filter, per sample k (time t_k, shear vector s_k):

    m_k   = |s_k|                                  shear magnitude, N
    r_k   = (m_k - m_{k-1}) / (t_k - t_{k-1})      raw rate, N/s
    f_k   = f_{k-1} + a_fast (r_k - f_{k-1})       smoothed rate (noise suppression)
    b_k   = b_{k-1} + a_slow (r_k - b_{k-1})       slow baseline of the rate
    out_k = |f_k - b_k|                            high-passed rate magnitude, N/s

with a = 1 - exp(-dt / tau), so the filter is consistent under uneven frame spacing
(frames dropped by latest-frame semantics). A step of D newtons between two frames
gives a peak of about D / dt * (a_fast - a_slow); a steady ramp decays to 0 with the
slow time constant. The first sample gives 0.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_FAST_TIME_CONSTANT_S = 0.03  # about one camera frame at 30 Hz
DEFAULT_BASELINE_TIME_CONSTANT_S = 0.5


class ShearTransientDetector:
    """Feed one shear sample per frame with `update`; returns shear_transient_n_s."""

    def __init__(
        self,
        fast_time_constant_s: float = DEFAULT_FAST_TIME_CONSTANT_S,
        baseline_time_constant_s: float = DEFAULT_BASELINE_TIME_CONSTANT_S,
    ):
        if not 0 < fast_time_constant_s < baseline_time_constant_s:
            raise ValueError(
                "need 0 < fast_time_constant_s < baseline_time_constant_s, got"
                f" {fast_time_constant_s:g} and {baseline_time_constant_s:g}"
            )
        self.fast_time_constant_s = fast_time_constant_s
        self.baseline_time_constant_s = baseline_time_constant_s
        self.reset()

    def reset(self) -> None:
        """Forget the history (e.g. after contact is lost and made again)."""
        self._last_time_s: float | None = None
        self._last_magnitude_n = 0.0
        self._fast_n_s = 0.0
        self._baseline_n_s = 0.0
        self.value_n_s = 0.0

    def update(self, time_s: float, shear_n: tuple[float, float] | np.ndarray) -> float:
        """Add the shear (N, any length vector) measured at `time_s`; returns N/s >= 0.

        Raises:
            ValueError: if `time_s` does not increase or the shear is not finite.
        """
        magnitude_n = float(np.linalg.norm(np.asarray(shear_n, dtype=float)))
        if not (math.isfinite(magnitude_n) and math.isfinite(time_s)):
            raise ValueError(f"shear sample must be finite, got t={time_s}, shear={shear_n}")
        if self._last_time_s is None:
            self._last_time_s, self._last_magnitude_n = time_s, magnitude_n
            return self.value_n_s
        dt_s = time_s - self._last_time_s
        if dt_s <= 0:
            raise ValueError(
                f"shear samples must come in time order: t={time_s:g} s after"
                f" t={self._last_time_s:g} s"
            )
        rate_n_s = (magnitude_n - self._last_magnitude_n) / dt_s
        fast = 1.0 - math.exp(-dt_s / self.fast_time_constant_s)
        slow = 1.0 - math.exp(-dt_s / self.baseline_time_constant_s)
        self._fast_n_s += fast * (rate_n_s - self._fast_n_s)
        self._baseline_n_s += slow * (rate_n_s - self._baseline_n_s)
        self._last_time_s, self._last_magnitude_n = time_s, magnitude_n
        self.value_n_s = abs(self._fast_n_s - self._baseline_n_s)
        return self.value_n_s


def shear_transient_series(
    times_s: np.ndarray,
    shear_n: np.ndarray,
    fast_time_constant_s: float = DEFAULT_FAST_TIME_CONSTANT_S,
    baseline_time_constant_s: float = DEFAULT_BASELINE_TIME_CONSTANT_S,
) -> np.ndarray:
    """The detector run over a recording: times (N,), shear (N,) or (N, 2) -> (N,) N/s."""
    times_s = np.asarray(times_s, dtype=float)
    shear_n = np.asarray(shear_n, dtype=float)
    if shear_n.ndim == 1:
        shear_n = shear_n[:, None]
    if len(times_s) != len(shear_n):
        raise ValueError(f"{len(times_s)} times but {len(shear_n)} shear samples")
    detector = ShearTransientDetector(fast_time_constant_s, baseline_time_constant_s)
    return np.array([detector.update(t, s) for t, s in zip(times_s, shear_n, strict=True)])
