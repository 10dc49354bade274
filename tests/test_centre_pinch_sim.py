"""centre_pinch on the simulator: why its spring needs its damper.

planar_reorient spins an ellipse whose width changes twice a turn, so both fingers open and
close 20 mm at some 2 Hz; the pinch's centre (half the difference of the fingers'
positions) rides on the split of the squeeze. Seed 16 of the drawn hands drops the ellipse
with an even squeeze (the centre walks to a finger's stop), and with the spring alone the
centre rings and the ringing grows.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.testing import make_backend, run_yaml

TREE = Path(__file__).resolve().parents[1] / "trees" / "planar_reorient.yaml"
SEED = 16
SPIN_S = 2.5  # the ringing reaches 20 mm within 2 s of spinning


class PinchCentre:
    """Run observer: the farthest the pinch's centre got from the mid-plane while spinning."""

    def __init__(self) -> None:
        self.farthest_m = 0.0

    def on_start(self, run) -> None:
        pass

    def on_tick(self, run) -> None:
        fingers = run.backend.devices.hand.state.fingers
        if abs(fingers["A"].roller_velocity_rad_s) < 0.1:  # not spinning yet
            return
        centre_m = (fingers["A"].grip_position_m - fingers["B"].grip_position_m) / 2
        self.farthest_m = max(self.farthest_m, abs(centre_m))

    def on_end(self, run, result) -> None:
        pass


@pytest.mark.slow
@pytest.mark.parametrize(
    ("stiffness_n_m", "damping_n_s_m", "bound_mm"),
    [(300.0, 0.0, None), (300.0, 30.0, 2.0)],
    ids=["spring alone", "spring and damper"],
)
def test_the_damper_keeps_a_spinning_ellipse_centred(
    sim_calibrated, stiffness_n_m, damping_n_s_m, bound_mm
):
    plugins = load_plugins()
    backend = make_backend(plugins, "planar_ellipse", SEED, backend="sim")
    observer = PinchCentre()
    sets = {
        "spin_duration_s": SPIN_S,
        "pinch_stiffness_n_m": stiffness_n_m,
        "pinch_damping_n_s_m": damping_n_s_m,
    }
    try:
        run = run_yaml(
            TREE.read_text(), backend, plugins, sets, timeout_s=10.0, observers=[observer]
        )
    finally:
        backend.close()
    assert run.result.outcome == "success", run.result.message
    if bound_mm is None:
        assert observer.farthest_m > 0.010  # rings
    else:
        assert observer.farthest_m < bound_mm / 1000
