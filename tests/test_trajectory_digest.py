"""A run is a pure function of the tree, the scene and the seed: these digests of the
simulated world's state, tick by tick, were recorded once and must not change unless a
change means to change what the hand does (then record them again and say why).

Record: `.venv/bin/python tests/test_trajectory_digest.py` prints the table below.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

TREES = Path(__file__).parents[1] / "trees"
SEEDS = range(2)

# tree -> seed -> (outcome, ticks, digest of qpos and qvel rounded to 1e-7 at every tick);
# recorded again on 2026-12-24 when the simulated cameras came to be mounted off the
# drawing (each finger's own, which calibration absorbs: the frames, and so the touch the
# trees react to, differ a little): the same outcomes, card_pick seed 1 in 416 ticks
# instead of 423; on the nominal hand without pokes. Again that day when the depth came to
# be integrated on a window round each separate part of a contact: the same outcomes and
# ticks (card_pick seed 1 unchanged). Again on 2026-12-24 when pen_rotate.yaml came to lift
# the pen 80 mm (60 ticks more) and roll it 1/cos(swing)^2 faster, the median
# of the swings felt over 0.2 s: the same outcomes. Again on 2026-12-25 when the photometric
# model came to take off what its network reads on an unchanged gel, and to be fitted on
# the flat gel far from its presses too (every depth changes a little): the same outcomes
# and ticks. Again on 2026-12-25 when card_pick.yaml came to back out rising 4 mm instead
# of 6: the same outcomes and ticks
RECORDED = {
    "card_pick": {
        0: ("success", 406, "ff50154da203215a"),
        1: ("success", 416, "2c7189dff8d3ee8c"),
    },
    "pen_rotate": {
        0: ("success", 1002, "894e74c56f55551e"),
        1: ("success", 1002, "2ca9ae1fbfd51547"),
    },
}


class TrajectoryDigest:
    """A run observer hashing the simulator's full state after every tick."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()

    def on_start(self, run) -> None:
        self._add(run)

    def on_tick(self, run) -> None:
        self._add(run)

    def on_end(self, run, result) -> None:
        pass

    def _add(self, run) -> None:
        data = run.backend.data
        for values in (data.qpos, data.qvel):
            self._hash.update(np.round(np.asarray(values), 7).tobytes())

    def hexdigest(self) -> str:
        return self._hash.hexdigest()[:16]


def run_digest(tree: str, seed: int) -> tuple[str, int, str]:
    from trrg_bt.runtime.launch import LaunchOptions, launch

    digest = TrajectoryDigest()
    # the nominal hand and no pokes: the trajectories recorded before scenes drew either
    options = LaunchOptions(
        tree=TREES / f"{tree}.yaml", backend="sim", seed=seed, ideal_hand=True, undisturbed=True
    )
    result = launch(options, observers=[digest])
    return result.outcome, result.ticks, digest.hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("tree", sorted(RECORDED))
def test_the_same_tree_scene_and_seed_give_the_recorded_trajectory(tree, seed, sim_calibrated):
    assert run_digest(tree, seed) == RECORDED[tree][seed]


if __name__ == "__main__":
    import os
    import tempfile

    from trrg_bt.drivers.sim.harness import make_sim
    from trrg_bt.runtime.launch import scene_opener
    from trrg_bt.sensors.calibration.directory import CALIBRATION_DIR_ENV, STAGES
    from trrg_bt.sensors.calibration.stages import SceneProcedures, calibrate

    root = Path(tempfile.mkdtemp())
    probe = make_sim("empty", 0)
    ids = {f: probe.sensor_id(f) for f in ("A", "B")}
    calibrate(
        SceneProcedures(scene_opener("sim")), "sim", ids, STAGES, root, report=lambda line: None
    )
    os.environ[CALIBRATION_DIR_ENV] = str(root)
    for name in sorted(RECORDED):
        print(f'    "{name}": {{')
        for seed in SEEDS:
            print(f"        {seed}: {run_digest(name, seed)!r},")
        print("    },")
