"""Registers the mock backend, its tactile sensor and its scenes.

The backend and sensor are registered by name and imported on first use, like the
simulator's, so that loading plugins stays cheap; so are the scenes' builders
(`scenes.build_<name>`), registered with the docs below.
"""

from __future__ import annotations

from trrg_bt.hal.scene import Scene
from trrg_bt.hooks.specs import hookimpl

BUILDERS = "trrg_bt.drivers.mock.scenes"  # build_<scene name>, imported on first build
SCENE_DOCS = {
    "empty": "No object: the hand in free space above the table (TCP start jittered +-5 mm).",
    "pen": (
        "A pen between the open fingers on a stand: radius 4-6 mm, centre +-1 mm off the"
        " mid-plane, roller friction 0.6-1.0; it rolls when both rollers grip it."
    ),
    "card_deck": (
        "4-8 cards on a 60 mm stand, their near edge overhanging it by 36 mm (+-2 mm along,"
        " +-5 mm across); the hand on its side, A below and B above the edge, 37 mm short"
        " of pinching it 7 mm deep. Rolling A into the deck (negative speed) slips the"
        " weakest interface, card friction 0.15-0.22, a group at a time (at least two"
        " groups); with only the top card left the shear jumps to 0.60-0.68 x the pinch."
    ),
}

MOCK_DOC = "Deterministic in-memory hand and arm with scripted tactile signals and faults."


@hookimpl
def trrg_register_backends(backends):
    backends.add_lazy("mock", "trrg_bt.drivers.mock.backend:MockBackend", doc=MOCK_DOC)


@hookimpl
def trrg_register_sensors(sensors):
    sensors.add_lazy("mock_tactile", "trrg_bt.drivers.mock.tactile:MockTactileSensor")


@hookimpl
def trrg_register_scenes(scenes):
    for name, doc in SCENE_DOCS.items():
        scenes.add(name, Scene(name, doc, builders={"mock": f"{BUILDERS}:build_{name}"}))
