"""The mock backend's scene config: every number that shapes a mock run, in one value.

Scene builders (scenes.py) draw these from a seeded RNG; tests override fields with
`dataclasses.replace`. A config plus the commands sent fully determines a run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from trrg_bt.hal import FINGERS, MAX_GRIP_POSITION_M, MAX_ROLLER_SPEED_RAD_S, Pose
from trrg_bt.roller_geometry import RollerGeometry

from .faults import Fault

ROLLER_RADIUS_M = RollerGeometry().mid_radius_m  # the rolling relations use mid-length

Vector2 = tuple[float, float]


@dataclass(frozen=True)
class HandLimits:
    """Speeds and geometry of the mock hand (fixed hardware, not randomised)."""

    grip_speed_m_s: float = 0.1  # base joint, per finger
    pivot_speed_rad_s: float = 3.0
    roller_max_speed_rad_s: float = MAX_ROLLER_SPEED_RAD_S
    roller_radius_m: float = ROLLER_RADIUS_M
    fingertip_z_m: float = 0.20  # TCP to a roller's lowest point, along tool z
    hold_force_n: float = 0.5  # grip force on both fingers that counts as holding


@dataclass(frozen=True)
class TactileConfig:
    """How the mock tactile cameras sample the world."""

    frame_rate_hz: float = 30.0
    latency_s: float = 0.02  # capture to availability
    phase_s: float = 0.0  # capture time of frame 0
    contact_threshold_n: float = 0.2  # total normal force that counts as contact
    force_noise_n: float = 0.0  # standard deviation, per frame
    shear_noise_n: float = 0.0  # standard deviation, per axis and frame
    noise_seed: int = 0
    stall_detect_s: float = 0.1  # a stalled camera is reported this long after it stops
    contact_area_per_n_mm2: float = 15.0
    max_contact_area_mm2: float = 400.0
    shear_stiffness_n_mm: float = 0.5  # gel: shear force per mm of marker displacement


@dataclass(frozen=True)
class ShearStep:
    """A scripted step change of one finger's shear at `time_s`: a transient on demand."""

    time_s: float
    delta_n: Vector2


@dataclass(frozen=True)
class TactileScript:
    """Per-finger overrides of what the mock tactile sensor reports, as functions of time.

    Unset fields report the world. `shear_n` replaces the world's shear; `shear_offset_n`
    and `shear_steps` add to it; `normal_force_n` replaces the world's normal force (and
    so decides contact).
    """

    centroid_mm: Callable[[float], Vector2] | None = None
    normal_force_n: Callable[[float], float] | None = None
    shear_n: Callable[[float], Vector2] | None = None
    shear_offset_n: Callable[[float], Vector2] | None = None
    shear_steps: tuple[ShearStep, ...] = ()


@dataclass(frozen=True)
class PenConfig:
    """A cylinder held with its axis along the rollers' axes (pivot 0)."""

    radius_m: float = 0.005
    center_offset_m: float = 0.0  # along the grasp axis, towards finger A
    stiffness_n_m: float = 5000.0  # pen + gel, per finger
    friction: float = 0.8  # roller-pen, sets the shear when the rollers disagree


@dataclass(frozen=True)
class CardDeckConfig:
    """A deck lying flat on the table; finger A's roller drives its top cards.

    Card i (0 = the top card at the start) drags `stack_sizes[i]` cards along until the
    roller has driven it `separation_distances_m[i]`; then it separates and is driven
    out (dropped) after another `drive_out_distance_m`.
    """

    center_m: Vector2 = (0.47, 0.0)  # deck centre on the table, base frame
    yaw_rad: float = 0.0
    card_size_m: Vector2 = (0.0889, 0.0635)  # poker card, long side along base x at yaw 0
    card_thickness_m: float = 0.0003
    n_cards: int = 12
    stack_sizes: tuple[int, ...] = (3,) * 12
    separation_distances_m: tuple[float, ...] = (0.008,) * 12
    drive_out_distance_m: float = 0.025
    stack_friction: float = 0.15  # shear / normal force while the stack slips together
    single_friction: float = 0.7  # after separation (the card buckles against finger B)
    shear_ramp_m: float = 0.004  # drive over which the slipping stack's shear builds up
    min_drive_force_n: float = 0.5  # roller A needs this much normal force to drive
    pinch_stiffness_n_m: float = 20000.0  # card edge between the rollers, per finger

    def __post_init__(self) -> None:
        for name in ("stack_sizes", "separation_distances_m"):
            if len(getattr(self, name)) != self.n_cards:
                raise ValueError(f"deck {name} needs one entry per card ({self.n_cards})")


@dataclass(frozen=True)
class MockSceneConfig:
    """One mock scene, fully built: initial poses, objects, sensor model, script, faults."""

    scene: str = "empty"
    tcp_pose: Pose = Pose((0.40, 0.0, 0.40), (math.pi, 0.0, 0.0))  # tool z points down
    grip_start_m: Vector2 = (MAX_GRIP_POSITION_M, MAX_GRIP_POSITION_M)  # fingers A, B
    hand: HandLimits = field(default_factory=HandLimits)
    tactile: TactileConfig = field(default_factory=TactileConfig)
    table_z_m: float = 0.0
    support_stiffness_n_m: float = 2000.0  # a roller pressed on the table or deck
    protective_stop_force_n: float = 100.0  # the arm stops if a roller is pushed harder
    pen: PenConfig | None = None
    deck: CardDeckConfig | None = None
    scripts: Mapping[str, TactileScript] = field(default_factory=dict)  # per finger
    faults: tuple[Fault, ...] = ()
    physics_dt_s: float = 0.005  # longest internal step; rolling relations are exact anyway

    def __post_init__(self) -> None:
        if self.pen is not None and self.deck is not None:
            raise ValueError("a mock scene holds a pen or a card deck, not both")
        unknown = set(self.scripts) - set(FINGERS)
        if unknown:
            raise ValueError(f"tactile scripts for unknown fingers {sorted(unknown)} (A or B)")
        if self.physics_dt_s <= 0:
            raise ValueError(f"physics_dt_s must be > 0, got {self.physics_dt_s:g}")
