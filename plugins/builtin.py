"""Registers the built-in node types, through the same hook an outside plugin would use."""

from __future__ import annotations

from trrg_bt.hookspecs import hookimpl

from .arm_moves import KeepRollerInPlace, MoveLinear, RotateWrist
from .cable_tracing import TraceCable
from .grip import Grasp, Release
from .object_motion import HoldContactCentred, ScrewObject, SetObjectTwist
from .rolling import Pivot, Roll, StopRollers
from .shear_control import ReactiveRoller, TrackShear
from .tactile_events import ContactDetected, WatchShearTransient
from .timing import Wait

NODE_TYPES = (
    Grasp,
    Release,
    Roll,
    StopRollers,
    Pivot,
    MoveLinear,
    RotateWrist,
    KeepRollerInPlace,
    Wait,
    ContactDetected,
    WatchShearTransient,
    SetObjectTwist,
    HoldContactCentred,
    ScrewObject,
    TrackShear,
    ReactiveRoller,
    TraceCable,
)


@hookimpl
def trrg_register_nodes(nodes) -> None:
    for node_type in NODE_TYPES:
        nodes.add(node_type)
