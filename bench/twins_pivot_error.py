"""A task tree and its open-loop twins on a hand whose pivots are not where their encoders say.

The simulated hand is ideal unless told otherwise: each pivot sits exactly at its encoder's
reading. A real one has a homing error (`HandParams.pivot_zero_error_rad`). With both
pivots off by the same angle the rollers are crossed by it, and rolling screws whatever
they hold along their axes (`tests/test_sim_physics.py`, the crossed-roller screw): a
spun disc walks towards the rollers' ends. Touch sees the contact leave the patch's middle
and steers it back; the twin, blind, does not.

For each of the task's trees this runs the same seeds twice, in this process: on the ideal
hand (the baseline) and with the pivots `--error-deg` off, each run judged from ground
truth by the tree's scorer. It prints the success counts and the erred hand's rate over
the ideal one's. Reports; exits 0 whatever the numbers (1 on an error).

    .venv/bin/python bench/twins_pivot_error.py [--task planar|pen|cable] [--seeds 10]
        [--error-deg BOTH | --error-deg A B]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys
from collections import Counter
from pathlib import Path

from trrg_bt.drivers.sim import scenes as sim_scenes
from trrg_bt.drivers.sim.plugin import SCENE_DOCS
from trrg_bt.hal.scene import Scene
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.tools.trials import run_trials

ROOT = Path(__file__).resolve().parent.parent
TREES = {
    "planar": ("trees/planar_reorient.yaml", "trees/planar_reorient_open_loop.yaml"),
    "pen": ("trees/pen_rotate.yaml", "trees/pen_rotate_open_loop.yaml"),
    "cable": (
        "trees/cable_trace.yaml",
        "trees/cable_trace_shear_open_loop.yaml",
        "trees/cable_trace_open_loop.yaml",
    ),
}
SCENE_OF_TASK = {"planar": "planar_ellipse", "pen": "pen", "cable": "cable"}


class PivotsOff:
    """A plugin adding `<scene>_nominal` (the scene on the nominal hand, without pokes) and
    `<scene>_pivots_off` (the same with its pivots erred)."""

    def __init__(self, scene: str, error_rad: tuple[float, float]):
        self.scene_name = f"{scene}_pivots_off"
        self.nominal_name = f"{scene}_nominal"
        self._scene = scene
        self._error_rad = error_rad

    @hookimpl
    def trrg_register_scenes(self, scenes):
        build = getattr(sim_scenes, f"build_{self._scene}")

        def nominal(rng):  # the seed's objects on the nominal hand, without pokes
            return build(rng).ideal_hand().undisturbed()

        def erred(rng):
            config = nominal(rng)
            hand = dataclasses.replace(config.hand, pivot_zero_error_rad=self._error_rad)
            return dataclasses.replace(config, hand=hand)

        doc = SCENE_DOCS[self._scene]
        nominal_doc = f"{doc} (nominal hand)"
        scenes.add(self.nominal_name, Scene(self.nominal_name, nominal_doc, {"sim": nominal}))
        erred_doc = f"{doc} (pivots off by {_degrees(self._error_rad)})"
        scenes.add(self.scene_name, Scene(self.scene_name, erred_doc, {"sim": erred}))


def _failure_kinds(report) -> str:
    """The scorer's failure reasons, counted by their words up to the first number or colon
    ("dropped after... x3, only... x1", "the cable went slack... x2")."""
    kinds = Counter(
        re.split(r"[:\d]", r.detail, maxsplit=1)[0].strip() for r in report.results if not r.success
    )
    return ", ".join(f"{kind}... x{count}" for kind, count in sorted(kinds.items()))


def _degrees(error_rad: tuple[float, float]) -> str:
    return "A {:+g} deg, B {:+g} deg".format(*(math.degrees(e) for e in error_rad))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(TREES), default="planar")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument(
        "--error-deg", type=float, nargs="+", default=[3.0], help="both pivots', or A's and B's"
    )
    args = parser.parse_args(argv)
    if len(args.error_deg) > 2:
        parser.error("--error-deg takes one angle (both pivots) or two (A, B)")
    error_rad = tuple(math.radians(v) for v in (args.error_deg * 2)[:2])
    scene = SCENE_OF_TASK[args.task]
    variant = PivotsOff(scene, error_rad)
    plugins = load_plugins(extra=[variant])
    seeds = range(args.seeds)
    print(f"{args.task}: seeds 0-{args.seeds - 1}, pivots off by {_degrees(error_rad)}")
    print(f"{'tree':42s} {'ideal hand':>11s} {'pivots off':>11s} {'ratio':>6s}")
    try:
        for tree in TREES[args.task]:
            reports = [
                run_trials(ROOT / tree, seeds, plugins=plugins, scene=on_scene)
                for on_scene in (variant.nominal_name, variant.scene_name)
            ]
            ideal, erred = (r.summary().successes for r in reports)
            ratio = f"{erred / ideal:.2f}" if ideal else "-"
            n = args.seeds
            print(f"{tree:42s} {ideal:>5d}/{n:<5d} {erred:>5d}/{n:<5d} {ratio:>6s}")
            for label, report in zip(("ideal hand", "pivots off"), reports, strict=True):
                if kinds := _failure_kinds(report):
                    print(f"    {label} failed: {kinds}")
    except Exception as error:  # a bench reports; a broken run is exit 1
        print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
