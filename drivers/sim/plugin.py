"""Registers the simulator backend (the default one), its scenes' sim set-ups and the
task scorers that judge runs from its ground truth.

The backend and the scorers are registered by name and imported on first use: MuJoCo
costs a second to import, and commands that only read trees never need it. Each scene is
registered with its doc (here, what `trrg-nodes` lists) and its builder by name
(`scenes.build_<name>`), so the config types load when a scene is first built.
"""

from __future__ import annotations

from trrg_bt.hal.scene import Scene
from trrg_bt.hooks.specs import hookimpl

BUILDERS = "trrg_bt.drivers.sim.scenes"  # build_<scene name>, imported on first build
SCENE_DOCS = {
    "empty": "No object: the hand in free space 0.2 m above the table (TCP start +-2 mm).",
    "pen": (
        "A pen (capsule, radius 4-6 mm, 120-150 mm, 8-20 g) on two posts between the rollers,"
        " centre +-1 mm off the mid-plane, yaw +-2 deg; roller friction 1.0-1.4; two pokes"
        " (0.2-0.6 N, 50-150 ms, 3-9 s in)."
    ),
    "card_deck": (
        "4-8 cards (88.9 x 63.5 x 0.3 mm, 1.6-2.0 g) on a 60 mm stand, their near edge"
        " overhanging it by 36 mm (position +-3 mm along, +-5 mm across, yaw +-5 deg), card"
        " friction 0.15-0.30 per card below the roller's 1.0-1.4; the hand on its side, A"
        " below and B above the cards' edge, 37 mm short of pinching it 7 mm deep; 0.5 ms"
        " physics steps."
    ),
    "sphere": (
        "A ball (radius 20-30 mm, 30-80 g, friction 0.4-0.8) on a post between the rollers:"
        " equal pivots cross the rollers and rolling screws it along tool y."
    ),
    "prism": (
        "A rectangular prism (half sizes 15-25 x 20-35 x 30-50 mm, 50-150 g) standing on the"
        " table between the rollers, which are at its mid-height."
    ),
    "planar_ellipse": (
        "An elliptic disc (semi-axes 25-35 mm along the grasp axis, 15-25 mm vertical, 8-12 mm"
        " thick) on two posts between the rollers, to spin about a horizontal axis; two pokes."
    ),
    "cable": (
        "A cable (flexcomp dim=1, radius 1.5-2.5 mm, 15-30 g/m) from an anchor 90-110 mm"
        " away, strung across the grasp (within 3 deg of horizontal, crossing within 3 mm of"
        " the rollers' mid-length, 60-70 mm free beyond), pinched by the rollers with their"
        " axes vertical: the hand tilted 30 deg about the grasp axis, pivots at +60/-60 deg;"
        " discrete integrator."
    ),
    "planar_irregular_a": (
        "An irregular convex disc (outline through 7 random radii in 20-32 mm, smoothed and"
        " convex-hulled; 8-12 mm thick, 10-30 g, friction 0.4-0.8) on two posts between the"
        " rollers, to spin about a horizontal axis; two pokes."
    ),
    "planar_irregular_b": (
        "An irregular convex disc (outline through 9 random radii in 16-34 mm, smoothed and"
        " convex-hulled; 8-12 mm thick, 10-30 g, friction 0.4-0.8) on two posts between the"
        " rollers, to spin about a horizontal axis; two pokes."
    ),
    "credit_card": (
        "A credit card (85.6 x 54 x 0.76 mm, 4.5-5.5 g, friction 0.3-0.6) upright in a"
        " slotted holder between the rollers (+-3 mm, yaw +-2 deg), 4 random embossed digits"
        " (0.4 mm relief) facing roller A; opposite roller commands feed it along tool z."
    ),
    "cup_turntable": (
        "A transparent cup (radius 35-42 mm, 80-100 mm tall, 40-90 g) with an embossed logo"
        " (+-30 deg from roller A) fixed on a turntable (hinge about world z, damping"
        " 0.001-0.004 N m s/rad); the rollers either side at the cup's mid-height."
    ),
    "calib_checkerboard": (
        "Calibration: each tactile camera sees the calibration tool's 7 x 8 checkerboard"
        " (3 mm squares) instead of the gel; frame k shows view k mod 20: the tool's two"
        " mounting positions, 10 hand-held poses drawn from the seed, then 8 that reach the"
        " patch's corners and edges."
    ),
    "calib_slow_roll": (
        "Calibration: nothing in contact (as empty); turn a roller slowly (e.g. 0.2 rad/s)"
        " and record the tactile cameras' reference frames."
    ),
    "calib_ball_press": (
        "Calibration: a static ball (radius 4 mm) on a stiff stand, its pole 2-4 mm past the"
        " mid-plane towards A, +-16 mm along the roller, +-6 mm in height; closing finger A"
        " presses it into A's sensing patch at the place its config records."
    ),
}

# Every task scene also draws the hand's build errors per seed (docs/simulator.md).
SIM_DOC = (
    "MuJoCo simulation of the TRRG on a kinematic UR5e: rolling contacts, synthetic"
    " tactile camera frames read by the perception pipeline."
)
SCORERS = {
    "card_pick": "trrg_bt.drivers.sim.scorers.card:card_pick_scorer",
    "pen_rotate": "trrg_bt.drivers.sim.scorers.spin:pen_rotate_scorer",
    "pen_axis": "trrg_bt.drivers.sim.scorers.pen_axis:pen_axis_scorer",
    "sphere_screw": "trrg_bt.drivers.sim.scorers.screw:sphere_screw_scorer",
    "sphere_path": "trrg_bt.drivers.sim.scorers.sphere_path:sphere_path_scorer",
    "planar_reorient": "trrg_bt.drivers.sim.scorers.spin:planar_reorient_scorer",
    "cable_trace": "trrg_bt.drivers.sim.scorers.cable:cable_trace_scorer",
    "scan_card": "trrg_bt.drivers.sim.scorers.scan:scan_card_scorer",
    "scan_cup": "trrg_bt.drivers.sim.scorers.scan:scan_cup_scorer",
    "prism_turn": "trrg_bt.drivers.sim.scorers.prism_turn:prism_turn_scorer",
    "roller_mode": "trrg_bt.drivers.sim.scorers.roller_modes:roller_mode_scorer",
}


@hookimpl
def trrg_register_backends(backends):
    backends.add_lazy("sim", "trrg_bt.drivers.sim.backend:SimBackend", doc=SIM_DOC)


@hookimpl
def trrg_register_scenes(scenes):
    for name, doc in SCENE_DOCS.items():
        scenes.add(name, Scene(name, doc, builders={"sim": f"{BUILDERS}:build_{name}"}))


@hookimpl
def trrg_register_scorers(scorers):
    for name, target in SCORERS.items():
        scorers.add_lazy(name, target)
