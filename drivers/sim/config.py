"""The simulator's scene config: every number that shapes a sim run, in one frozen value.

Scene builders (scenes.py) draw the randomised fields from a seeded RNG; tests override
fields with `dataclasses.replace`. A config plus the commands sent fully determines a
run: the MJCF is generated from it (model.py) and MuJoCo is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from trrg_bt.errors import did_you_mean
from trrg_bt.hal.arm import Pose
from trrg_bt.hand_model.limits import FINGERS, MAX_GRIP_FORCE_N, MAX_GRIP_POSITION_M
from trrg_bt.hand_model.roller_geometry import RollerGeometry

Vector2 = tuple[float, float]
Vector3 = tuple[float, float, float]

ROLLER_GEAR_RATIO = 331.0  # paper: sized for 68.3 N at a rolling resistance of 0.4
TOOL_DOWN_RAD: Vector3 = (math.pi, 0.0, 0.0)  # TCP rotation vector with tool z at the table
NOMINAL_BACKLASH_RAD = math.radians(0.5)  # the ideal hand's gear dead band
# A build's errors by the name a run keeps them by (`--hand-errors`), and their fields
BUILD_ERRORS = {
    "pivot_zero": "pivot_zero_error_rad",
    "roller_radius": "roller_radius_error_m",
    "roller_motion": "roller_motion_scale",
    "grip_zero": "grip_zero_error_m",
    "backlash": "backlash_rad",
}


@dataclass(frozen=True)
class HandParams:
    """The hand's fixed hardware: dimensions, masses, drive gains and limits.

    Finger frames: finger A's is the tool frame (x from the mid-plane towards A, z along
    tool z, away from the flange); finger B's is the same hardware turned 180 deg about
    tool z. Joint signs follow the HAL convention the mock also uses: a positive roller
    velocity turns either roller about tool -y at pivot 0 (equal commands spin an object
    held between the rollers; roller A's positive sense drives a card under it towards
    B), and a positive pivot turns a roller about its own outward grasp normal (equal
    pivots cross the rollers: the screw configuration).
    """

    roller: RollerGeometry = field(default_factory=RollerGeometry)
    roller_mesh_n_u: int = 9  # rings along the roller; odd puts a ring at mid-length
    roller_mesh_n_v: int = 128  # vertices around: 20 mm x (1 - cos(pi/128)) = 0.6 um facets
    roller_mass_kg: float = 0.030  # acrylic tube + gel
    roller_center_z_m: float = 0.180  # TCP to roller centre along tool z (lowest point 0.20)
    # base joint: XM430-W350 through the four-bar, modelled as a slide along the grasp axis
    finger_mass_kg: float = 0.10
    grip_armature_kg: float = 0.2  # reflected servo rotor inertia at the fingertip
    grip_kp_n_m: float = 2.0e5  # servo position gain at the fingertip
    grip_kv_n_s_m: float = 400.0  # servo damping (with velocity feed-forward)
    grip_speed_m_s: float = 0.1  # setpoint profile velocity
    grip_accel_m_s2: float = 0.5  # profile acceleration: free motion reads ~0.4 N
    grip_force_ramp_n_s: float = MAX_GRIP_FORCE_N / 0.1  # limit rises over 0.1 s at most
    # gel + fingertip compliance: along the grasp normal and along the finger
    gel_normal_stiffness_n_m: float = 1.5e4  # 68.3 N -> 4.6 mm
    gel_normal_damping_n_s_m: float = 40.0
    gel_along_stiffness_n_m: float = 2.0e3  # pressing on a deck: 2 mm -> 4 N
    gel_along_damping_n_s_m: float = 15.0
    gel_range_m: float = 0.008
    head_mass_kg: float = 0.040  # roller head without the roller: hub, pivot motor
    # pivot: micro DC motor through a five-bar, position controlled
    pivot_kp_n_m_rad: float = 5.0
    pivot_kv_n_m_s_rad: float = 0.05
    pivot_torque_limit_n_m: float = 0.5
    pivot_speed_rad_s: float = 3.0  # setpoint rate
    pivot_armature_kg_m2: float = 1.0e-4
    # where each pivot (A, B) truly sits minus where its encoder says: the homing error of
    # the five-bar. Commands and readings are in the encoder's frame, as on the hand; the
    # +-90 deg stops are the true angle's, so the encoder reads them off by the error.
    pivot_zero_error_rad: tuple[float, float] = (0.0, 0.0)
    # roller: micro DC motor, spur gears, ratio 331, non-backdrivable
    roller_gear_ratio: float = ROLLER_GEAR_RATIO
    roller_max_speed_rad_s: float = 10.0
    roller_torque_limit_n_m: float = 0.6  # at the roller: 0.4 x 68.3 N x 20 mm = 0.55 N m
    roller_stiffness_n_m_rad: float = 50.0  # motor position loop, seen at the roller
    roller_damping_n_m_s_rad: float = 0.12
    roller_armature_kg_m2: float = 1.0e-4  # motor rotor x 331^2
    backlash_rad: float = NOMINAL_BACKLASH_RAD  # total dead band between motor and roller
    backlash_friction_n_m: float = 2.0e-4  # gear-mesh drag inside the dead band
    roller_friction: float = 1.2  # gel; contacts take the larger of two geoms' values
    arm_armature: float = 1.0e3  # the flange's prescribed joint: contacts barely move it
    # A build's errors, per finger (A, B); the defaults are the nominal hand (scenes.py draws
    # them per seed, docs/simulator.md "The imperfect hand"). Roller radius: the gel cast
    # thicker or thinner, the same all along the roller. Roller motion scale: how far the
    # roller truly turns per radian its motor encoder reports (and is commanded), from the
    # gearbox's true ratio and the motor board's speed loop. Base-joint zero: where the
    # roller surface truly is minus where the base joint reads (the four-bar's assembly
    # and the servo horn's zero); commands and readings are in the read frame.
    roller_radius_error_m: tuple[float, float] = (0.0, 0.0)
    roller_motion_scale: tuple[float, float] = (1.0, 1.0)
    grip_zero_error_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in (
            "grip_kp_n_m",
            "grip_speed_m_s",
            "grip_accel_m_s2",
            "grip_force_ramp_n_s",
            "gel_normal_stiffness_n_m",
            "gel_along_stiffness_n_m",
            "pivot_speed_rad_s",
            "roller_gear_ratio",
            "roller_max_speed_rad_s",
            "roller_torque_limit_n_m",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"hand {name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.backlash_rad < math.radians(10):
            raise ValueError(f"hand backlash_rad must be in [0, 10 deg), got {self.backlash_rad}")
        if len(self.pivot_zero_error_rad) != 2 or any(
            not abs(e) < math.radians(10) for e in self.pivot_zero_error_rad
        ):
            raise ValueError(
                "hand pivot_zero_error_rad must be two angles (A, B) within +-10 deg,"
                f" got {self.pivot_zero_error_rad}"
            )

        _check_pair("roller_radius_error_m", self.roller_radius_error_m, 0.002)
        _check_pair("grip_zero_error_m", self.grip_zero_error_m, 0.005)
        if len(self.roller_motion_scale) != 2 or any(
            not 0.8 < s < 1.2 for s in self.roller_motion_scale
        ):
            raise ValueError(
                "hand roller_motion_scale must be two factors (A, B) within 0.8-1.2,"
                f" got {self.roller_motion_scale}"
            )

    @property
    def roller_radius_m(self) -> float:
        """Nominal roller radius at mid-length (20 mm): what the hand's software assumes."""
        return self.roller.mid_radius_m

    def roller_geometry(self, finger: str) -> RollerGeometry:
        """`finger`'s roller as built: the nominal barrel, its gel `roller_radius_error_m`
        thicker all along (a smaller D0 grows every radius by the same amount)."""
        error_m = self.roller_radius_error_m[FINGERS.index(finger)]
        if error_m == 0.0:
            return self.roller
        return replace(self.roller, d0_m=self.roller.d0_m - error_m)

    def nominal(self) -> HandParams:
        """This hand without its build's errors: the design as drawn (the ideal hand)."""
        return replace(
            self,
            pivot_zero_error_rad=(0.0, 0.0),
            backlash_rad=NOMINAL_BACKLASH_RAD,
            roller_radius_error_m=(0.0, 0.0),
            roller_motion_scale=(1.0, 1.0),
            grip_zero_error_m=(0.0, 0.0),
        )

    def keeping(self, errors: Iterable[str]) -> HandParams:
        """The nominal hand with only the named build errors of this one (`BUILD_ERRORS`):
        which of a seed's errors breaks a task, found one error at a time."""
        errors = tuple(errors)
        unknown = [e for e in errors if e not in BUILD_ERRORS]
        if unknown:
            raise ValueError(
                f"unknown build error '{unknown[0]}'{did_you_mean(unknown[0], BUILD_ERRORS)};"
                f" the errors are {', '.join(BUILD_ERRORS)}"
            )
        kept = {BUILD_ERRORS[e]: getattr(self, BUILD_ERRORS[e]) for e in errors}
        return replace(self.nominal(), **kept)

    def build_record(self) -> dict[str, list[float] | float]:
        """The build's errors in the units people read them in, per finger (A, B)."""
        return {
            "pivot_zero_error_deg": [round(math.degrees(e), 3) for e in self.pivot_zero_error_rad],
            "roller_radius_error_mm": [round(e * 1e3, 4) for e in self.roller_radius_error_m],
            "roller_motion_scale": [round(s, 5) for s in self.roller_motion_scale],
            "grip_zero_error_mm": [round(e * 1e3, 4) for e in self.grip_zero_error_m],
            "backlash_deg": round(math.degrees(self.backlash_rad), 3),
        }


def _check_pair(name: str, values: tuple[float, float], limit: float) -> None:
    if len(values) != 2 or any(not abs(v) < limit for v in values):
        raise ValueError(f"hand {name} must be two values (A, B) within +-{limit:g}, got {values}")


@dataclass(frozen=True)
class ContactParams:
    """Contact and solver settings that hold rolling without slip (see drivers/sim/README.md)."""

    timestep_s: float = 0.001
    integrator: str = "implicitfast"  # "discrete" for scenes with a flex cable
    cone: str = "elliptic"
    impratio: float = 10.0
    condim: int = 4  # sliding + torsional friction: condim 3 lets a sphere spin
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.0001, 0.5, 2.0)
    torsional_friction_m: float = 0.002
    # MuJoCo 4 scales the solvers' termination criteria by the trace of the inertia
    # matrix, which the flange's armature dominates: hence the tiny tolerances. The
    # noslip pass removes the soft contacts' creep (1-5 % slip under load without it).
    solver_iterations: int = 50
    solver_tolerance: float = 1e-10
    noslip_iterations: int = 10
    noslip_tolerance: float = 1e-10

    def __post_init__(self) -> None:
        if self.integrator not in ("Euler", "RK4", "implicit", "implicitfast", "discrete"):
            raise ValueError(f"unknown MuJoCo integrator '{self.integrator}'")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"cone must be 'elliptic' or 'pyramidal', got '{self.cone}'")
        if self.condim not in (1, 3, 4, 6):
            raise ValueError(f"condim must be 1, 3, 4 or 6, got {self.condim}")
        if not 0 < self.timestep_s <= 0.01:
            raise ValueError(f"timestep_s must be in (0, 0.01], got {self.timestep_s}")


@dataclass(frozen=True)
class TableConfig:
    """The table top: a plane at `top_z_m` in the arm's base frame."""

    top_z_m: float = 0.0
    friction: float = 0.6


@dataclass(frozen=True)
class PenConfig:
    """A pen (capsule) on two posts between the open fingers, its axis along tool y."""

    radius_m: float = 0.005
    length_m: float = 0.14  # cylinder part; plus a hemisphere at each end
    mass_kg: float = 0.012
    friction: float = 0.6
    center_m: Vector3 = (0.40, 0.0, 0.22)
    yaw_rad: float = 0.0  # about world z, from the rollers' axes
    post_friction: float = 0.3
    post_spacing_m: float = 0.10  # the posts stand clear of the 56 mm rollers


@dataclass(frozen=True)
class CardDeckConfig:
    """Free cards (thin boxes) on a static block (the rest of the deck); card 0 is on top.

    Contacts take the larger friction of the two geoms, so card-card friction is the
    larger of two cards' values and roller-card friction the roller's (higher) value.
    The block keeps the deck top above finger B, which hangs over the bare table.

    Card-card contacts use `card_solref` (the cards' solmix is 0, so a card's contact
    with anything else keeps the other geom's settings): a rigid card pinched at its edge
    is a lever whose far end, 80 mm out, moves as a ~0.5 g mass; the default 4 ms time
    constant lets it sink further into the card below than a card is thick, and MuJoCo's
    box-box test then pushes it out of the far side (cards pass through each other). The
    scene also needs a 0.5 ms timestep (scenes.DECK_TIMESTEP_S); docs/simulator.md.
    """

    n_cards: int = 6
    card_size_m: Vector2 = (0.0889, 0.0635)  # poker card, long side along x at yaw 0
    card_thickness_m: float = 0.0003
    card_mass_kg: float = 0.0018
    card_frictions: tuple[float, ...] = (0.25,) * 6  # per card, top first
    card_solref: tuple[float, float] = (0.002, 1.0)  # card-card contacts: 4 timesteps of 0.5 ms
    center_m: Vector2 = (0.4945, 0.0)
    yaw_rad: float = 0.0
    base_height_m: float = 0.006  # static block under the free cards (20 cards' worth)
    base_inset_m: float = 0.0  # the block's near (-x) side this far in from the cards' edge
    base_friction: float = 0.5  # above any card's: the lowest free card stays put

    def __post_init__(self) -> None:
        if self.base_height_m < 0:
            raise ValueError(f"deck base_height_m must be >= 0, got {self.base_height_m}")
        if self.n_cards < 1:
            raise ValueError(f"a deck needs at least one card, got {self.n_cards}")
        if len(self.card_frictions) != self.n_cards:
            raise ValueError(f"deck card_frictions needs one entry per card ({self.n_cards})")

    @property
    def top_z_m(self) -> float:
        """Height of the deck top above the table."""
        return self.base_height_m + self.n_cards * self.card_thickness_m


@dataclass(frozen=True)
class SphereConfig:
    """A ball on a ring-like stand (three small posts) between the open fingers."""

    radius_m: float = 0.025
    mass_kg: float = 0.050
    friction: float = 0.6
    center_m: Vector3 = (0.40, 0.0, 0.22)
    post_friction: float = 0.3


@dataclass(frozen=True)
class PrismConfig:
    """A rectangular prism standing on the table (the rolling vs. regrasping experiment)."""

    half_size_m: Vector3 = (0.02, 0.03, 0.04)
    mass_kg: float = 0.08
    friction: float = 0.6
    center_m: Vector2 = (0.40, 0.0)
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class EllipseConfig:
    """A planar elliptic disc (a convex mesh) on two posts, its face normal along tool y."""

    semi_axes_m: Vector2 = (0.030, 0.020)  # in the x-z plane at the start
    thickness_m: float = 0.010
    mass_kg: float = 0.020
    friction: float = 0.6
    center_m: Vector3 = (0.40, 0.0, 0.22)
    post_friction: float = 0.3
    n_vertices: int = 64


@dataclass(frozen=True)
class CableConfig:
    """A flexible cable (1D flexcomp) from an anchor, passing between the rollers.

    It starts straight along `direction` (a unit vector from the anchor to the free end):
    down for a hanging cable, sideways for one strung across the grasp.
    """

    length_m: float = 0.30
    radius_m: float = 0.002
    n_vertices: int = 31
    mass_kg: float = 0.010
    young_pa: float = 5.0e7
    anchor_m: Vector3 = (0.40, 0.0, 0.36)  # the pinned end, fixed to the world
    friction: float = 0.6
    direction: Vector3 = (0.0, 0.0, -1.0)


@dataclass(frozen=True)
class IrregularConfig:
    """An irregular convex planar disc on two posts, its face normal along tool y.

    The outline (objects.irregular_outline) is a closed curve through `radii_m` at equal
    angles from `phase_rad`, smoothed by trigonometric interpolation and convex-hulled,
    re-centred on its area centroid, in the local x-z plane; extruded by `thickness_m`
    into a convex mesh. `name` tells the scene's shapes apart (body and geom name).
    """

    radii_m: tuple[float, ...] = (0.030, 0.022, 0.026, 0.020, 0.028)
    phase_rad: float = 0.0
    thickness_m: float = 0.010
    mass_kg: float = 0.020
    friction: float = 0.6
    center_m: Vector3 = (0.40, 0.0, 0.22)
    post_friction: float = 0.3
    n_vertices: int = 64
    name: str = "irregular"

    def __post_init__(self) -> None:
        if len(self.radii_m) < 3 or min(self.radii_m) <= 0:
            raise ValueError(f"an irregular disc needs >= 3 radii > 0, got {self.radii_m}")


@dataclass(frozen=True)
class CreditCardConfig:
    """An ID-1 card (85.6 x 54 x 0.76 mm) standing upright in a slotted holder, its faces
    normal to the grasp axis, embossed digits (seven-segment strokes, `relief_m` proud)
    on the face towards finger A: the rollers close on it and feed it along tool z.

    `digits` are drawn left to right along the card's long side (world y at yaw 0);
    `digits_center_m` is the digit line's centre on the face (along, up) from the card's
    centre. The card's bottom `slot_depth_m` sits between the holder's two walls.
    """

    size_m: Vector2 = (0.0856, 0.054)  # along world y at yaw 0, vertical
    thickness_m: float = 0.00076
    mass_kg: float = 0.005
    friction: float = 0.5
    center_m: Vector3 = (0.40, 0.0, 0.22)
    yaw_rad: float = 0.0
    digits: tuple[int, ...] = (4, 5, 3, 9)
    digit_size_m: Vector2 = (0.003, 0.0045)  # width, height
    digit_pitch_m: float = 0.0045
    stroke_m: float = 0.0006
    relief_m: float = 0.0004
    digits_center_m: Vector2 = (0.0, 0.0)
    slot_depth_m: float = 0.008
    slot_clearance_m: float = 0.0002  # each side of the card
    holder_friction: float = 0.3

    def __post_init__(self) -> None:
        if any(not 0 <= d <= 9 for d in self.digits):
            raise ValueError(f"card digits must be 0-9, got {self.digits}")


@dataclass(frozen=True)
class CupTurntableConfig:
    """A transparent cup (a ring of `n_segments` wall boxes and a base disc) with an
    embossed logo (raised boxes) fixed on a turntable: a hinge about world z with light
    damping, on a static pedestal. The logo faces `logo_angle_rad` (from world +x, about
    world z) at the start; the turntable starts at angle 0.
    """

    outer_radius_m: float = 0.040
    wall_m: float = 0.002
    height_m: float = 0.090
    mass_kg: float = 0.060
    friction: float = 0.5
    center_m: Vector2 = (0.40, 0.0)
    n_segments: int = 24
    logo_angle_rad: float = 0.0
    logo_relief_m: float = 0.0005
    platter_radius_m: float = 0.050
    platter_thickness_m: float = 0.006
    platter_mass_kg: float = 0.100
    pedestal_height_m: float = 0.10
    turntable_damping_n_m_s_rad: float = 0.002

    @property
    def cup_bottom_z_offset_m(self) -> float:
        """Cup bottom above the table top."""
        return self.pedestal_height_m + self.platter_thickness_m


@dataclass(frozen=True)
class CalibBallConfig:
    """A rigid ball of known radius on a stiff stand (both static world geoms), for the
    tactile calibration: closing finger A presses the ball into A's sensing patch.

    `center_m` is the ball's centre (world); A's roller meets its +x pole,
    (x + radius, y, z). `along_roller_m` and `height_m` are where that is on the patch:
    from roller A's mid-length along world y (= A's positive rolling axis with the tool
    down) and above the roller centre.
    """

    radius_m: float = 0.004
    center_m: Vector3 = (0.401, 0.0, 0.22)
    friction: float = 0.6
    along_roller_m: float = 0.0
    height_m: float = 0.0
    stand_half_width_m: float = 0.002


SceneObject = (
    PenConfig
    | CardDeckConfig
    | SphereConfig
    | PrismConfig
    | EllipseConfig
    | CableConfig
    | IrregularConfig
    | CreditCardConfig
    | CupTurntableConfig
    | CalibBallConfig
)


@dataclass(frozen=True)
class CameraTiming:
    """When the (future) tactile cameras capture and deliver, per finger.

    The roller angle a frame shows is the true angle at its capture time, which trails
    the motor encoder by `latency_s` plus the backlash: why the paper reads an optical
    encoder band in the image instead of the motor encoder.
    """

    frame_rate_hz: float = 30.0
    latency_s: float = 0.020  # capture to availability
    phase_s: float = 0.0  # capture time of frame 0


@dataclass(frozen=True)
class CheckerboardViews:
    """The camera-calibration scene: instead of the gel, each tactile camera sees the
    calibration tool's 7 x 8 checkerboard, as before the stator is assembled (Fig. 7B).

    Frame k shows view k mod `views`: views 0 and 1 the tool's two known mounting
    positions (the extrinsics), then `random_views` hand-held poses drawn from `seed`, then
    `reaching_views` poses that bring corners out to the patch's corners and edges.
    """

    random_views: int = 10
    reaching_views: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if self.random_views + self.reaching_views < 3 or not 0 <= self.reaching_views <= 8:
            raise ValueError(
                "camera calibration needs >= 3 free views and 0-8 reaching views, got"
                f" {self.random_views} + {self.reaching_views}"
            )

    @property
    def views(self) -> int:
        return 2 + self.random_views + self.reaching_views


@dataclass(frozen=True)
class Poke:
    """A push on an object, as a finger would give it: `force_n` (world frame) at the body's
    centre of mass from `start_s` for `duration_s`: the pen and planar scenes' disturbances."""

    body: str
    start_s: float
    duration_s: float
    force_n: Vector3

    def __post_init__(self) -> None:
        if self.start_s < 0 or self.duration_s <= 0:
            raise ValueError(f"a poke needs start_s >= 0 and duration_s > 0, got {self}")

    def active(self, time_s: float) -> bool:
        return self.start_s <= time_s < self.start_s + self.duration_s


@dataclass(frozen=True)
class SimSceneConfig:
    """One sim scene, fully built: start pose, hand, contact settings, table, objects."""

    scene: str = "empty"
    tcp_pose: Pose = Pose((0.40, 0.0, 0.40), TOOL_DOWN_RAD)
    grip_start_m: Vector2 = (MAX_GRIP_POSITION_M, MAX_GRIP_POSITION_M)  # fingers A, B
    pivot_start_rad: Vector2 = (0.0, 0.0)
    hand: HandParams = field(default_factory=HandParams)
    contact: ContactParams = field(default_factory=ContactParams)
    table: TableConfig | None = field(default_factory=TableConfig)
    objects: tuple[SceneObject, ...] = ()
    cameras: CameraTiming = field(default_factory=CameraTiming)
    protective_stop_force_n: float = 150.0  # net contact force on the hand that stops the arm
    history_s: float = 1.0  # how far back roller angles and contacts can be looked up
    checkerboard: CheckerboardViews | None = None  # the cameras see a board, not the gel
    pokes: tuple[Poke, ...] = ()  # pushes on objects during the run (disturbances)

    def __post_init__(self) -> None:
        for name, grip in zip(FINGERS, self.grip_start_m, strict=True):
            if not 0.0 <= grip <= MAX_GRIP_POSITION_M:
                raise ValueError(
                    f"finger {name} grip_start_m = {grip:g} is outside [0, {MAX_GRIP_POSITION_M}]"
                )
        kinds = [type(o).__name__ for o in self.objects]
        duplicated = sorted({k for k in kinds if kinds.count(k) > 1})
        if duplicated:
            raise ValueError(f"a sim scene holds at most one object of each kind: {duplicated}")
        if any(isinstance(o, CableConfig) for o in self.objects) and (
            self.contact.integrator != "discrete"
        ):
            raise ValueError("a flex cable needs contact.integrator='discrete' (MuJoCo 4)")

    def ideal_hand(self) -> SimSceneConfig:
        """This scene on the nominal hand: none of the build's drawn errors (exact kinematics)."""
        return replace(self, hand=self.hand.nominal())

    def keeping_errors(self, errors: Iterable[str]) -> SimSceneConfig:
        """This scene on a hand with only the named errors of its drawn build."""
        return replace(self, hand=self.hand.keeping(errors))

    def undisturbed(self) -> SimSceneConfig:
        """This scene without its pokes."""
        return replace(self, pokes=())

    def build_record(self) -> dict[str, Any]:
        """The hand's build errors and the pokes, as plain data (trial results, the header)."""
        return {
            **self.hand.build_record(),
            "pokes": [
                {
                    "body": poke.body,
                    "start_s": round(poke.start_s, 3),
                    "duration_s": round(poke.duration_s, 3),
                    "force_n": [round(f, 3) for f in poke.force_n],
                }
                for poke in self.pokes
            ],
        }

    def object_of(self, kind: type) -> SceneObject | None:
        """The scene's object of `kind` (e.g. PenConfig), or None."""
        return next((o for o in self.objects if isinstance(o, kind)), None)
