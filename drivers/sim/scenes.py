"""The simulator's scenes, each randomised by seed within the ranges below.

Every builder takes a seeded RNG and draws, in a fixed order, within these ranges
(uniform unless noted); the same seed always gives the same `SimSceneConfig`. Builders
only make configs (no MuJoCo import); `plugin.py` registers each as `build_<scene name>`
with the scene's doc.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from trrg_bt.drivers.sim.build_errors import draw_pokes, drawn_build, uniform
from trrg_bt.drivers.sim.config import (
    TOOL_DOWN_RAD,
    CableConfig,
    CalibBallConfig,
    CameraTiming,
    CardDeckConfig,
    CheckerboardViews,
    ContactParams,
    CreditCardConfig,
    CupTurntableConfig,
    EllipseConfig,
    HandParams,
    IrregularConfig,
    PenConfig,
    PrismConfig,
    SimSceneConfig,
    SphereConfig,
    TableConfig,
)
from trrg_bt.drivers.sim.physics.objects import irregular_outline
from trrg_bt.hal.arm import Pose
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.hand_model.rotations import rotation_matrix, rotation_vector

# every scene
TCP_HOME_M = (0.40, 0.0, 0.40)
TCP_JITTER_M = 0.002  # start position, per axis
ROLLER_FRICTION_RANGE = (1.0, 1.4)  # gel
TABLE_FRICTION_RANGE = (0.5, 0.7)
CAMERA_LATENCY_RANGE_S = (0.015, 0.025)

# pen
PEN_RADIUS_RANGE_M = (0.004, 0.006)
PEN_LENGTH_RANGE_M = (0.12, 0.15)
PEN_MASS_RANGE_KG = (0.008, 0.020)
PEN_FRICTION_RANGE = (0.4, 0.8)
PEN_OFFSET_RANGE_M = (-0.001, 0.001)  # along the grasp axis, from the mid-plane
PEN_AXIAL_RANGE_M = (-0.005, 0.005)  # along its own axis
PEN_YAW_RANGE_RAD = (-math.radians(2.0), math.radians(2.0))
PEN_START_GAP_M = 0.02  # each roller this far from the pen at the start

# card deck
DECK_CARDS_RANGE = (4, 8)  # inclusive
CARD_FRICTION_RANGE = (0.15, 0.30)  # per card; card-card contacts take the larger
CARD_MASS_RANGE_KG = (0.0016, 0.0020)
DECK_POSITION_JITTER_M = (0.003, 0.005)  # along the approach (x), across it (y)
DECK_YAW_RANGE_RAD = (-math.radians(5.0), math.radians(5.0))
DECK_STAND_HEIGHT_M = 0.06  # the cards lie on a stand this high, roller A hangs below them
DECK_OVERHANG_M = 0.036  # the cards' near edge sticks out over the stand's edge by this
DECK_START_GRIP_M = 0.01  # both fingers: a 20 mm gap round the deck's edge
DECK_APPROACH_M = 0.037  # roller contact lines this far in from the cards' edge after reaching
DECK_PINCH_INSET_M = 0.007  # ... minus this: where the rollers pinch the cards
DECK_ROLLERS_X_M = 0.45  # the roller centres' x at the start
# A pinched rigid card is a lever: a far-end contact that opens for one step lets ~0.3 N
# fling the far end (~0.5 g) by F dt^2 / m, 0.6 mm at 1 ms, through a 0.3 mm card.
DECK_TIMESTEP_S = 0.0005

# sphere
SPHERE_RADIUS_RANGE_M = (0.020, 0.030)
SPHERE_MASS_RANGE_KG = (0.030, 0.080)
SPHERE_FRICTION_RANGE = (0.4, 0.8)
SPHERE_START_GAP_M = 0.01

# prism
PRISM_HALF_X_RANGE_M = (0.017, 0.023)  # along the grasp axis
# its half-width across the fingers, as a multiple of half x: rolled between rigid rollers,
# a face carries the prism past its corner only while the face's half-length is under
# mu times the prism's half-width (the normal force's lever about the axis against
# friction's); a longer face wedges at about 30 deg (docs/experiments.md)
PRISM_ASPECT_RANGE = (1.0, 1.15)
PRISM_HALF_Z_RANGE_M = (0.030, 0.050)
PRISM_MASS_RANGE_KG = (0.05, 0.15)
PRISM_FRICTION_RANGE = (0.4, 0.8)
PRISM_YAW_RANGE_RAD = (-math.radians(3.0), math.radians(3.0))
PRISM_START_GAP_M = 0.01

# planar ellipse
ELLIPSE_A_RANGE_M = (0.025, 0.035)  # semi-axis along the grasp axis
ELLIPSE_B_RANGE_M = (0.015, 0.025)  # vertical semi-axis
ELLIPSE_THICKNESS_RANGE_M = (0.008, 0.012)
ELLIPSE_MASS_RANGE_KG = (0.010, 0.030)
ELLIPSE_FRICTION_RANGE = (0.4, 0.8)
ELLIPSE_START_GAP_M = 0.01

# cable: strung from an anchor across the grasp; the hand is tilted about the grasp axis
# so that the rollers, at pivots of +-60 deg, feed it horizontally with their axes
# vertical (gravity pulls it along them), leaving the pivots room to steer both ways
CABLE_SPAN_RANGE_M = (0.09, 0.11)  # anchor to the grasp
CABLE_FREE_END_RANGE_M = (0.06, 0.07)  # beyond the grasp
CABLE_RADIUS_RANGE_M = (0.0015, 0.0025)
CABLE_DENSITY_RANGE_KG_PER_M = (0.015, 0.03)
CABLE_FRICTION_RANGE = (0.4, 0.8)
CABLE_TILT_RANGE_RAD = (-math.radians(3.0), math.radians(3.0))  # off horizontal, and yaw
CABLE_HEIGHT_RANGE_M = (-0.003, 0.003)  # crossing point off the rollers' mid-length
CABLE_PINCH_M = 0.0002  # the rollers start pressed this far into it
CABLE_PIVOT_RAD = math.radians(60.0)  # finger A; B at minus this
CABLE_IMPRATIO = 100.0  # at the default 10 a pinched cable creeps through above ~0.15 N

# planar irregular discs (a: 7 control radii, b: 9 with a wider spread: sharper bends);
# the smoothed outline's radius is stretched to span the range (objects.irregular_outline)
IRREGULAR_A_RADII_RANGE_M = (0.020, 0.032)  # per control radius
IRREGULAR_A_N_RADII = 7
IRREGULAR_B_RADII_RANGE_M = (0.016, 0.034)
IRREGULAR_B_N_RADII = 9
IRREGULAR_PHASE_RANGE_RAD = (0.0, 2 * math.pi)  # where the first control radius points
IRREGULAR_THICKNESS_RANGE_M = (0.008, 0.012)
IRREGULAR_MASS_RANGE_KG = (0.010, 0.030)
IRREGULAR_FRICTION_RANGE = (0.4, 0.8)
IRREGULAR_START_GAP_M = 0.01

# credit card (ID-1 size fixed; 4 random digits)
CREDIT_CARD_MASS_RANGE_KG = (0.0045, 0.0055)
CREDIT_CARD_FRICTION_RANGE = (0.3, 0.6)
CREDIT_CARD_ALONG_RANGE_M = (-0.003, 0.003)  # card centre along the roller axes
CREDIT_CARD_HEIGHT_RANGE_M = (-0.003, 0.003)  # card centre above the roller centres
CREDIT_CARD_YAW_RANGE_RAD = (-math.radians(2.0), math.radians(2.0))
CREDIT_CARD_DIGITS_ALONG_RANGE_M = (-0.005, 0.005)  # digit line centre on the face
CREDIT_CARD_DIGITS_UP_RANGE_M = (-0.008, -0.004)  # below the card's centre, as on a card
CREDIT_CARD_N_DIGITS = 4
CREDIT_CARD_START_GAP_M = 0.01

# cup on a turntable
CUP_RADIUS_RANGE_M = (0.035, 0.042)  # outer
CUP_HEIGHT_RANGE_M = (0.080, 0.100)
CUP_MASS_RANGE_KG = (0.040, 0.090)
CUP_FRICTION_RANGE = (0.4, 0.7)
CUP_LOGO_ANGLE_RANGE_RAD = (-math.radians(30.0), math.radians(30.0))  # from roller A's side
CUP_POSITION_JITTER_M = 0.002
TURNTABLE_DAMPING_RANGE_N_M_S_RAD = (0.001, 0.004)
CUP_START_GAP_M = 0.01

# calibration: slow roll (nothing in contact) and the ball press
CALIB_SLOW_ROLL_RAD_S = 0.2  # suggested roller speed while recording reference frames
CALIB_BALL_RADIUS_M = 0.004  # fixed: the known indenter
CALIB_BALL_POLE_RANGE_M = (0.002, 0.004)  # ball's +x pole beyond the mid-plane, towards A
# Where the ball presses, along roller A's axis from its mid-length and above the roller
# centre. Round the roller as far as the ball's stand lets: above +6 mm the roller meets
# the stand under the ball first; below, to -10 mm (the contact 8.6 mm round the roller).
# The photometric model reads slopes from each pixel's place too, so a part of the gel it
# never saw pressed reads worse. Along, +-16 mm: farther, the barrel's slope moves the
# contact off the ball's own place along the roller. The ball's pole is moved out by where
# the roller reaches less (`_roller_shortfall_m`).
CALIB_BALL_ALONG_RANGE_M = (-0.016, 0.016)
CALIB_BALL_HEIGHT_RANGE_M = (-0.010, 0.006)
CALIB_BALL_FRICTION_RANGE = (0.4, 0.8)
CALIB_BALL_START_GAP_M = 0.01  # roller A's surface from the ball's pole at the start


def build_empty(rng: np.random.Generator) -> SimSceneConfig:
    """Nothing to touch but the table; the TCP 0.4 m above it."""
    base = _task_common(rng)
    return replace(base, scene="empty", tcp_pose=_jittered(rng, TCP_HOME_M))


def build_pen(rng: np.random.Generator) -> SimSceneConfig:
    """A pen on two posts between the open fingers, its axis along the rollers' axes."""
    base = _task_common(rng)
    tcp_pose = _jittered(rng, TCP_HOME_M)
    radius_m = uniform(rng, PEN_RADIUS_RANGE_M)
    length_m = uniform(rng, PEN_LENGTH_RANGE_M)
    mass_kg = uniform(rng, PEN_MASS_RANGE_KG)
    friction = uniform(rng, PEN_FRICTION_RANGE)
    offset_m = uniform(rng, PEN_OFFSET_RANGE_M)
    axial_m = uniform(rng, PEN_AXIAL_RANGE_M)
    yaw_rad = uniform(rng, PEN_YAW_RANGE_RAD)
    x, y, z = _roller_centre_m(tcp_pose, base.hand)
    pen = PenConfig(
        radius_m=radius_m,
        length_m=length_m,
        mass_kg=mass_kg,
        friction=friction,
        center_m=(x + offset_m, y + axial_m, z),
        yaw_rad=yaw_rad,
    )
    grip_m = radius_m + PEN_START_GAP_M
    return replace(
        base,
        scene="pen",
        tcp_pose=tcp_pose,
        grip_start_m=(grip_m, grip_m),
        objects=(pen,),
        pokes=draw_pokes(rng, "pen"),
    )


def build_card_deck(rng: np.random.Generator) -> SimSceneConfig:
    """A deck on a stand, its near edge overhanging; the hand lies on its side facing it.

    The grasp axis is vertical, finger A below the cards and B above, the fingers pointing
    at the deck along +x with the deck's edge centred in the gap between the rollers
    `DECK_APPROACH_M` in front of their contact lines: moving the TCP that far along +x
    puts the cards' edge between the rollers, `DECK_PINCH_INSET_M` deep. Both sensing
    patches then face the cards.
    """
    base = _task_common(rng)
    n_cards = int(rng.integers(DECK_CARDS_RANGE[0], DECK_CARDS_RANGE[1] + 1))
    frictions = tuple(float(v) for v in rng.uniform(*CARD_FRICTION_RANGE, n_cards))
    mass_kg = uniform(rng, CARD_MASS_RANGE_KG)
    jitter_x = uniform(rng, (-DECK_POSITION_JITTER_M[0], DECK_POSITION_JITTER_M[0]))
    jitter_y = uniform(rng, (-DECK_POSITION_JITTER_M[1], DECK_POSITION_JITTER_M[1]))
    yaw_rad = uniform(rng, DECK_YAW_RANGE_RAD)
    card = CardDeckConfig()
    hand = base.hand
    edge_x = DECK_ROLLERS_X_M + DECK_APPROACH_M - DECK_PINCH_INSET_M + jitter_x
    deck = CardDeckConfig(
        n_cards=n_cards,
        card_mass_kg=mass_kg,
        card_frictions=frictions,
        center_m=(edge_x + card.card_size_m[0] / 2, jitter_y),
        yaw_rad=yaw_rad,
        base_height_m=DECK_STAND_HEIGHT_M,
        base_inset_m=DECK_OVERHANG_M,
    )
    table_z_m = base.table.top_z_m if base.table is not None else 0.0
    mid_z = table_z_m + deck.base_height_m + n_cards * deck.card_thickness_m / 2
    # tool down, turned about y until the fingers point along +x, then about x until A is below
    rotation = (
        rotation_matrix((math.pi, 0.0, 0.0))
        @ rotation_matrix((0.0, -math.pi / 2, 0.0))
        @ rotation_matrix(TOOL_DOWN_RAD)
    )
    return replace(
        base,
        scene="card_deck",
        tcp_pose=_tcp_with_rollers_at((DECK_ROLLERS_X_M, 0.0, mid_z), rotation, hand),
        grip_start_m=(DECK_START_GRIP_M, DECK_START_GRIP_M),
        contact=replace(base.contact, timestep_s=DECK_TIMESTEP_S),
        objects=(deck,),
    )


def build_sphere(rng: np.random.Generator) -> SimSceneConfig:
    """A ball on a post between the open fingers, for screw motions with crossed rollers."""
    base = _task_common(rng)
    tcp_pose = _jittered(rng, TCP_HOME_M)
    radius_m = uniform(rng, SPHERE_RADIUS_RANGE_M)
    sphere = SphereConfig(
        radius_m=radius_m,
        mass_kg=uniform(rng, SPHERE_MASS_RANGE_KG),
        friction=uniform(rng, SPHERE_FRICTION_RANGE),
        center_m=_roller_centre_m(tcp_pose, base.hand),
    )
    grip_m = radius_m + SPHERE_START_GAP_M
    return replace(
        base, scene="sphere", tcp_pose=tcp_pose, grip_start_m=(grip_m, grip_m), objects=(sphere,)
    )


def build_prism(rng: np.random.Generator) -> SimSceneConfig:
    """A rectangular prism standing on the table, the rollers around its mid-height."""
    base = _task_common(rng)
    half_x_m = uniform(rng, PRISM_HALF_X_RANGE_M)
    half = (
        half_x_m,
        half_x_m * uniform(rng, PRISM_ASPECT_RANGE),
        uniform(rng, PRISM_HALF_Z_RANGE_M),
    )
    prism = PrismConfig(
        half_size_m=half,
        mass_kg=uniform(rng, PRISM_MASS_RANGE_KG),
        friction=uniform(rng, PRISM_FRICTION_RANGE),
        center_m=(TCP_HOME_M[0], TCP_HOME_M[1]),
        yaw_rad=uniform(rng, PRISM_YAW_RANGE_RAD),
    )
    table_z_m = base.table.top_z_m if base.table is not None else 0.0
    tcp_z = table_z_m + half[2] + base.hand.roller_center_z_m
    grip_m = half[0] + PRISM_START_GAP_M
    return replace(
        base,
        scene="prism",
        tcp_pose=Pose((TCP_HOME_M[0], TCP_HOME_M[1], tcp_z), TOOL_DOWN_RAD),
        grip_start_m=(grip_m, grip_m),
        objects=(prism,),
    )


def build_planar_ellipse(rng: np.random.Generator) -> SimSceneConfig:
    """An elliptic disc on two posts between the open fingers, to spin about tool y."""
    base = _task_common(rng)
    tcp_pose = _jittered(rng, TCP_HOME_M)
    a_m, b_m = uniform(rng, ELLIPSE_A_RANGE_M), uniform(rng, ELLIPSE_B_RANGE_M)
    ellipse = EllipseConfig(
        semi_axes_m=(a_m, b_m),
        thickness_m=uniform(rng, ELLIPSE_THICKNESS_RANGE_M),
        mass_kg=uniform(rng, ELLIPSE_MASS_RANGE_KG),
        friction=uniform(rng, ELLIPSE_FRICTION_RANGE),
        center_m=_roller_centre_m(tcp_pose, base.hand),
    )
    grip_m = a_m + ELLIPSE_START_GAP_M
    return replace(
        base,
        scene="planar_ellipse",
        tcp_pose=tcp_pose,
        grip_start_m=(grip_m, grip_m),
        objects=(ellipse,),
        pokes=draw_pokes(rng, "ellipse"),
    )


def build_cable(rng: np.random.Generator) -> SimSceneConfig:
    """A cable from an anchor at world -y, strung horizontally across the grasp through
    the rollers, which start pinching it with their axes vertical."""
    base = _task_common(rng)
    home = _jittered(rng, TCP_HOME_M)
    x, y, z = _roller_centre_m(home, base.hand)
    tilted = rotation_matrix(TOOL_DOWN_RAD) @ rotation_matrix((math.pi / 2 - CABLE_PIVOT_RAD, 0, 0))
    tcp_pose = _tcp_with_rollers_at((x, y, z), tilted, base.hand)
    span_m = uniform(rng, CABLE_SPAN_RANGE_M)
    length_m = span_m + uniform(rng, CABLE_FREE_END_RANGE_M)
    pitch, yaw = (uniform(rng, CABLE_TILT_RANGE_RAD) for _ in range(2))
    direction = (
        math.cos(pitch) * math.sin(yaw),
        math.cos(pitch) * math.cos(yaw),
        math.sin(pitch),
    )  # from the anchor towards world +y, through the grasp
    crossing = np.array([x, y, z + uniform(rng, CABLE_HEIGHT_RANGE_M)])
    radius_m = uniform(rng, CABLE_RADIUS_RANGE_M)
    cable = CableConfig(
        length_m=length_m,
        radius_m=radius_m,
        mass_kg=length_m * uniform(rng, CABLE_DENSITY_RANGE_KG_PER_M),
        friction=uniform(rng, CABLE_FRICTION_RANGE),
        anchor_m=tuple((crossing - span_m * np.array(direction)).tolist()),
        direction=direction,
    )
    grip_m = radius_m - CABLE_PINCH_M
    return replace(
        base,
        scene="cable",
        tcp_pose=tcp_pose,
        grip_start_m=(grip_m, grip_m),
        pivot_start_rad=(CABLE_PIVOT_RAD, -CABLE_PIVOT_RAD),
        # MuJoCo has no noslip pass for flexes: stiffer friction (impratio) holds the
        # cable instead, so that it creeps through the rollers only near the friction limit
        contact=replace(
            base.contact, integrator="discrete", noslip_iterations=0, impratio=CABLE_IMPRATIO
        ),
        objects=(cable,),
    )


def build_planar_irregular_a(rng: np.random.Generator) -> SimSceneConfig:
    """An irregular convex disc (5 smoothed random radii) on two posts between the rollers."""
    return _planar_irregular(
        rng, "planar_irregular_a", IRREGULAR_A_N_RADII, IRREGULAR_A_RADII_RANGE_M
    )


def build_planar_irregular_b(rng: np.random.Generator) -> SimSceneConfig:
    """An irregular convex disc (7 smoothed random radii) on two posts between the rollers."""
    return _planar_irregular(
        rng, "planar_irregular_b", IRREGULAR_B_N_RADII, IRREGULAR_B_RADII_RANGE_M
    )


def _planar_irregular(
    rng: np.random.Generator, scene: str, n_radii: int, radii_range_m: tuple[float, float]
) -> SimSceneConfig:
    base = _task_common(rng)
    tcp_pose = _jittered(rng, TCP_HOME_M)
    radii_m = tuple(float(r) for r in rng.uniform(*radii_range_m, n_radii))
    shape = IrregularConfig(
        radii_m=radii_m,
        phase_rad=uniform(rng, IRREGULAR_PHASE_RANGE_RAD),
        thickness_m=uniform(rng, IRREGULAR_THICKNESS_RANGE_M),
        mass_kg=uniform(rng, IRREGULAR_MASS_RANGE_KG),
        friction=uniform(rng, IRREGULAR_FRICTION_RANGE),
        center_m=_roller_centre_m(tcp_pose, base.hand),
        name=scene.removeprefix("planar_"),
    )
    outline = irregular_outline(shape.radii_m, shape.phase_rad, shape.n_vertices)
    grip_m = float(np.abs(outline[:, 0]).max()) + IRREGULAR_START_GAP_M
    return replace(
        base,
        scene=scene,
        tcp_pose=tcp_pose,
        grip_start_m=(grip_m, grip_m),
        objects=(shape,),
        pokes=draw_pokes(rng, shape.name),
    )


def build_credit_card(rng: np.random.Generator) -> SimSceneConfig:
    """A credit card upright in a slotted holder between the open rollers, digits towards A."""
    base = _task_common(rng)
    tcp_pose = _jittered(rng, TCP_HOME_M)
    x, y, z = _roller_centre_m(tcp_pose, base.hand)
    digits = tuple(int(d) for d in rng.integers(0, 10, CREDIT_CARD_N_DIGITS))
    card = CreditCardConfig(
        mass_kg=uniform(rng, CREDIT_CARD_MASS_RANGE_KG),
        friction=uniform(rng, CREDIT_CARD_FRICTION_RANGE),
        center_m=(
            x,
            y + uniform(rng, CREDIT_CARD_ALONG_RANGE_M),
            z + uniform(rng, CREDIT_CARD_HEIGHT_RANGE_M),
        ),
        yaw_rad=uniform(rng, CREDIT_CARD_YAW_RANGE_RAD),
        digits=digits,
        digits_center_m=(
            uniform(rng, CREDIT_CARD_DIGITS_ALONG_RANGE_M),
            uniform(rng, CREDIT_CARD_DIGITS_UP_RANGE_M),
        ),
    )
    grip_m = card.thickness_m / 2 + card.relief_m + CREDIT_CARD_START_GAP_M
    return replace(
        base, scene="credit_card", tcp_pose=tcp_pose, grip_start_m=(grip_m, grip_m), objects=(card,)
    )


def build_cup_turntable(rng: np.random.Generator) -> SimSceneConfig:
    """A cup with a logo on a damped turntable, the rollers either side at its mid-height."""
    base = _task_common(rng)
    radius_m = uniform(rng, CUP_RADIUS_RANGE_M)
    height_m = uniform(rng, CUP_HEIGHT_RANGE_M)
    jitter = rng.uniform(-CUP_POSITION_JITTER_M, CUP_POSITION_JITTER_M, 2)
    cup = CupTurntableConfig(
        outer_radius_m=radius_m,
        height_m=height_m,
        mass_kg=uniform(rng, CUP_MASS_RANGE_KG),
        friction=uniform(rng, CUP_FRICTION_RANGE),
        center_m=(TCP_HOME_M[0] + float(jitter[0]), TCP_HOME_M[1] + float(jitter[1])),
        logo_angle_rad=uniform(rng, CUP_LOGO_ANGLE_RANGE_RAD),
        turntable_damping_n_m_s_rad=uniform(rng, TURNTABLE_DAMPING_RANGE_N_M_S_RAD),
    )
    table_z_m = base.table.top_z_m if base.table is not None else 0.0
    tcp_z = table_z_m + cup.cup_bottom_z_offset_m + height_m / 2 + base.hand.roller_center_z_m
    grip_m = radius_m + cup.logo_relief_m + CUP_START_GAP_M
    return replace(
        base,
        scene="cup_turntable",
        tcp_pose=Pose((TCP_HOME_M[0], TCP_HOME_M[1], tcp_z), TOOL_DOWN_RAD),
        grip_start_m=(grip_m, grip_m),
        objects=(cup,),
    )


def build_calib_slow_roll(rng: np.random.Generator) -> SimSceneConfig:
    """As empty: nothing touches the rollers, for reference frames while a roller turns."""
    base = _common(rng)
    return replace(base, scene="calib_slow_roll", tcp_pose=_jittered(rng, TCP_HOME_M))


def build_calib_checkerboard(rng: np.random.Generator) -> SimSceneConfig:
    """As empty, but the tactile cameras see the calibration tool's checkerboard."""
    base = _common(rng)
    views = CheckerboardViews(seed=int(rng.integers(2**31)))
    return replace(
        base, scene="calib_checkerboard", tcp_pose=_jittered(rng, TCP_HOME_M), checkerboard=views
    )


def build_calib_ball_press(rng: np.random.Generator) -> SimSceneConfig:
    """A static 4 mm ball on a stand just past the mid-plane: closing A presses it into A's
    sensing patch at (`along_roller_m`, `height_m`) of the `CalibBallConfig`."""
    base = _common(rng)
    tcp_pose = _jittered(rng, TCP_HOME_M)
    x, y, z = _roller_centre_m(tcp_pose, base.hand)
    pole_m = uniform(rng, CALIB_BALL_POLE_RANGE_M)
    along_m = uniform(rng, CALIB_BALL_ALONG_RANGE_M)
    height_m = uniform(rng, CALIB_BALL_HEIGHT_RANGE_M)
    pole_m += _roller_shortfall_m(along_m, height_m)
    ball = CalibBallConfig(
        radius_m=CALIB_BALL_RADIUS_M,
        center_m=(x + pole_m - CALIB_BALL_RADIUS_M, y + along_m, z + height_m),
        friction=uniform(rng, CALIB_BALL_FRICTION_RANGE),
        along_roller_m=along_m,
        height_m=height_m,
    )
    grip_m = pole_m + CALIB_BALL_START_GAP_M
    return replace(
        base,
        scene="calib_ball_press",
        tcp_pose=tcp_pose,
        grip_start_m=(grip_m, grip_m),
        objects=(ball,),
    )


def _roller_shortfall_m(along_m: float, height_m: float) -> float:
    """How much less far towards the ball roller A's surface reaches at (`along_m`,
    `height_m`) than at its middle's top: the barrel narrows to its ends and curves away
    above and below its centre. The calibration ball's pole is moved out by it, so that a
    closing finger presses the ball wherever it is placed (without, a ball far along and
    high was missed: the finger closed fully and the load cell read 0 N)."""
    roller = RollerGeometry()
    radius_m = float(roller.radius_at(math.asin(along_m / roller.r0_m)))
    return roller.mid_radius_m - math.sqrt(radius_m**2 - height_m**2)


def _common(rng: np.random.Generator) -> SimSceneConfig:
    """What every scene draws first: roller and table friction, camera latency."""
    hand = HandParams(roller_friction=uniform(rng, ROLLER_FRICTION_RANGE))
    table = TableConfig(friction=uniform(rng, TABLE_FRICTION_RANGE))
    cameras = CameraTiming(
        latency_s=uniform(rng, CAMERA_LATENCY_RANGE_S),
        phase_s=uniform(rng, (0.0, 1.0 / CameraTiming().frame_rate_hz)),
    )
    return SimSceneConfig(hand=hand, contact=ContactParams(), table=table, cameras=cameras)


def _task_common(rng: np.random.Generator) -> SimSceneConfig:
    """`_common`'s draws on a hand with its build's errors, drawn from the seed's own
    stream for the hand (the calibration scenes keep the nominal hand: a sensor is
    calibrated on its rig, whatever hand it goes into later)."""
    (hand_rng,) = rng.spawn(1)  # spawning leaves `rng`'s draws as they were
    base = _common(rng)
    return replace(base, hand=drawn_build(hand_rng, base.hand))


def _jittered(rng: np.random.Generator, position_m: tuple[float, float, float]) -> Pose:
    jitter = rng.uniform(-TCP_JITTER_M, TCP_JITTER_M, 3)
    return Pose(tuple(float(p + j) for p, j in zip(position_m, jitter, strict=True)), TOOL_DOWN_RAD)


def _tcp_with_rollers_at(
    centre_m: tuple[float, float, float], rotation: np.ndarray, hand: HandParams
) -> Pose:
    """The TCP pose, turned by `rotation`, that puts the roller centres' midpoint there."""
    tcp = np.asarray(centre_m) - rotation @ np.array([0.0, 0.0, hand.roller_center_z_m])
    return Pose(tuple(float(v) for v in tcp), tuple(float(v) for v in rotation_vector(rotation)))


def _roller_centre_m(tcp_pose: Pose, hand: HandParams) -> tuple[float, float, float]:
    """Where the roller centres' midpoint is with the tool pointing down."""
    x, y, z = tcp_pose.position_m
    return (x, y, z - hand.roller_center_z_m)
