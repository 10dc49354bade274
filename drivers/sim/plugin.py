"""Registers the simulator backend (the default one), its scenes' sim set-ups and the
task scorers that judge runs from its ground truth."""

from __future__ import annotations

from trrg_bt.hookspecs import hookimpl


@hookimpl
def trrg_register_backends(backends):
    from .backend import SimBackend

    backends.add("sim", SimBackend)


@hookimpl
def trrg_register_scenes(scenes):
    from .scenes import SCENES

    for scene in SCENES:
        scenes.add(scene.name, scene)


@hookimpl
def trrg_register_scorers(scorers):
    from .cable_scorer import cable_trace_scorer
    from .scorers import card_pick_scorer
    from .screw_scorer import sphere_screw_scorer
    from .spin_scorer import pen_rotate_scorer, planar_reorient_scorer

    scorers.add("card_pick", card_pick_scorer)
    scorers.add("pen_rotate", pen_rotate_scorer)
    scorers.add("sphere_screw", sphere_screw_scorer)
    scorers.add("planar_reorient", planar_reorient_scorer)
    scorers.add("cable_trace", cable_trace_scorer)
