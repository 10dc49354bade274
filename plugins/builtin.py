"""Registers the built-in node types and controllers, through the hooks an outside plugin uses."""

from __future__ import annotations

from trrg_bt.hand_model.contact_kinematics import RollerContactKinematics
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.plugins.arm_moves import KeepRollerInPlace, MoveLinear, RotateWrist
from trrg_bt.plugins.cable_tracing import TraceCable
from trrg_bt.plugins.contact_location import FeelContactLocation
from trrg_bt.plugins.controllers import CENTRING_LOOP, CONTACT_KINEMATICS, PICentringLoop
from trrg_bt.plugins.grip import CentrePinch, Grasp, Release
from trrg_bt.plugins.object_motion import HoldContactCentred, SetObjectTwist
from trrg_bt.plugins.rolling import Pivot, Roll, StopRollers
from trrg_bt.plugins.scanning import (
    SURFACE_SCAN,
    SURFACE_SCAN_DOC,
    SURFACE_SCANNER,
    RecordScan,
    WriteScan,
)
from trrg_bt.plugins.screwing import ScrewAlongPath, ScrewObject
from trrg_bt.plugins.shear_control import ReactiveRoller, TrackShear
from trrg_bt.plugins.tactile_events import ContactDetected, WatchShearTransient
from trrg_bt.plugins.timing import Wait

NODE_TYPES = (
    Grasp,
    CentrePinch,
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
    ScrewAlongPath,
    TrackShear,
    ReactiveRoller,
    TraceCable,
    FeelContactLocation,
    RecordScan,
    WriteScan,
)


@hookimpl
def trrg_register_nodes(nodes) -> None:
    for node_type in NODE_TYPES:
        nodes.add(node_type)


@hookimpl
def trrg_register_controllers(controllers) -> None:
    """The paper's contact kinematics for its barrel rollers, and the PI centring loop;
    a plugin replaces either with `controllers.replace(name, obj)`."""
    controllers.add(CONTACT_KINEMATICS, RollerContactKinematics())
    controllers.add(CENTRING_LOOP, PICentringLoop)
    # the tactile scans' stacking and reconstruction are perception: named here, imported
    # (with OpenCV) from the sensors' package only when a run loads its controllers
    controllers.add_lazy(SURFACE_SCAN, SURFACE_SCANNER, doc=SURFACE_SCAN_DOC)
