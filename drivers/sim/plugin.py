"""Registers the simulator backend (the default one) and its scenes' sim set-ups."""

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
