"""Ground truth of a mock run: what really happened, for tests and scoring only.

Behaviours never see it: it is reachable from `MockBackend.ground_truth()`, not from the
devices a run context holds.
"""

from __future__ import annotations

from dataclasses import dataclass

from trrg_bt.hal import Pose


@dataclass(frozen=True)
class PenTruth:
    radius_m: float
    angle_rad: float  # about its own axis, since the start
    axial_offset_m: float  # along its axis, from pivoted rollers
    held: bool


@dataclass(frozen=True)
class DeckTruth:
    phase: str  # resting | sliding | single | lifted
    cards_on_deck: int
    cards_in_grasp: int  # cards moving with roller A or pinched between the rollers
    cards_held: int  # cards lifted off the deck in the pinch
    cards_dropped: int  # driven out or released
    drive_m: float  # how far roller A has driven the current top card
    stack_size: int  # cards the current top card drags before separating
    separation_distance_m: float
    separated_at_s: float | None  # time of the latest separation


@dataclass(frozen=True)
class GroundTruth:
    """The world at `time_s`: the object's true state, contact forces, faults so far."""

    time_s: float
    scene: str
    tcp_pose: Pose
    contact_force_n: dict[str, float]  # per finger: grip + table/deck contact
    pen: PenTruth | None
    deck: DeckTruth | None
    faults: tuple[str, ...]  # messages of the faults that have fired
