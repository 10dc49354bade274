"""Registers the simulator backend and its scenes' sim set-ups.

Not yet an entry point (the mock stays the default backend until card picking works on
the sim); `load_plugins(extra=[trrg_bt.drivers.sim.plugin])` adds it to a run.
"""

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
