"""The roller actuation modes (paper Fig. 4F), each shown by a tree in
trees/actuation_modes/ and judged on the simulator from ground truth by the
`roller_mode` scorer: grasping (locked rollers hold a pulled cable), reactive (they give
way to it) and active (they spin a pen)."""

from __future__ import annotations

from pathlib import Path

import pytest

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.tools.trials import run_trials

MODES = Path(__file__).parents[1] / "trees" / "actuation_modes"
PLUGINS = load_plugins()


def run_mode(name: str):
    (trial,) = run_trials(MODES / f"{name}.yaml", [1], plugins=PLUGINS).results
    assert trial.error is None, trial.error
    assert trial.outcome == "success", trial.message
    return trial


@pytest.mark.slow
def test_grasping_holds_a_pull_that_the_reactive_mode_gives_way_to(sim_calibrated):
    """The same 15 mm pull on the pinched cable: locked rollers stay still and the cable
    pulls hard on them; reactive ones turn in opposite senses and the pull stays lower."""
    grasping = run_mode("grasping")
    assert grasping.success, grasping.detail
    reactive = run_mode("reactive")
    assert reactive.success, reactive.detail
    held = grasping.data["turned_rad"]
    assert max(abs(v) for v in held.values()) <= 0.05
    gave = reactive.data["turned_rad"]
    assert gave["A"] * gave["B"] < 0 and min(abs(v) for v in gave.values()) > 0.1
    locked_pull_n = -grasping.data["net_roller_force_n"][1]  # towards the anchor: world -y
    reactive_pull_n = -reactive.data["net_roller_force_n"][1]
    assert locked_pull_n > 0.4
    assert reactive_pull_n < 0.7 * locked_pull_n, (reactive_pull_n, locked_pull_n)


@pytest.mark.slow
def test_active_rollers_spin_the_pen(sim_calibrated):
    """Both rollers driven the same way for 1.5 s at 2 rad/s: the pen spins about
    its own axis by most of what rolling without slip gives."""
    active = run_mode("active")
    assert active.success, active.detail
    turned = active.data["turned_rad"]
    assert min(abs(v) for v in turned.values()) > 2.0  # most of the 3 rad commanded
    assert abs(active.data["pen_spin_rad"]) > 4.0  # 20 mm rollers on a pen of 4-6 mm radius
