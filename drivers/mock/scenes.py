"""The mock's scenes: `empty`, `pen` and `card_deck`, each randomised by seed.

Every builder takes a seeded RNG and draws, in a fixed order, within the ranges below;
the same seed always gives the same `MockSceneConfig`.
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.hal import Pose
from trrg_bt.scene import Scene

from .config import (
    CardDeckConfig,
    HandLimits,
    MockSceneConfig,
    PenConfig,
    TactileConfig,
)

# Ranges every scene randomises (uniform unless noted).
TCP_JITTER_M = 0.005  # start position, per axis
LATENCY_RANGE_S = (0.015, 0.025)
FORCE_NOISE_RANGE_N = (0.01, 0.03)
SHEAR_NOISE_RANGE_N = (0.005, 0.015)

PEN_RADIUS_RANGE_M = (0.004, 0.006)
PEN_OFFSET_RANGE_M = (-0.001, 0.001)
PEN_FRICTION_RANGE = (0.6, 1.0)

DECK_CARDS_RANGE = (10, 20)  # inclusive
DECK_POSITION_JITTER_M = 0.005
DECK_YAW_RANGE_RAD = (-math.radians(5.0), math.radians(5.0))
STACK_SIZE_RANGE = (2, 4)  # inclusive: cards the top card drags before separating
SEPARATION_RANGE_M = (0.004, 0.012)
DRIVE_OUT_RANGE_M = (0.020, 0.030)
STACK_FRICTION_RANGE = (0.10, 0.20)
SINGLE_FRICTION_RANGE = (0.55, 0.80)
SUPPORT_STIFFNESS_RANGE_N_M = (1600.0, 2400.0)

DECK_START_GRIP_M = 0.02  # both fingers
DECK_NEAR_EDGE_M = 0.005  # deck edge beyond the TCP, along base x
DECK_CLEARANCE_M = 0.02  # roller A's lowest point above the deck top at the start

_DOWN = (math.pi, 0.0, 0.0)  # tool z pointing at the table


def build_empty(rng: np.random.Generator) -> MockSceneConfig:
    """Nothing to touch but the table; the TCP 0.4 m above it."""
    return MockSceneConfig(
        scene="empty", tcp_pose=_jittered(rng, (0.40, 0.0, 0.40)), tactile=_tactile(rng)
    )


def build_pen(rng: np.random.Generator) -> MockSceneConfig:
    """A pen on a stand between the open fingers, its axis along the rollers' axes."""
    tcp_pose = _jittered(rng, (0.40, 0.0, 0.40))
    tactile = _tactile(rng)
    pen = PenConfig(
        radius_m=float(rng.uniform(*PEN_RADIUS_RANGE_M)),
        center_offset_m=float(rng.uniform(*PEN_OFFSET_RANGE_M)),
        friction=float(rng.uniform(*PEN_FRICTION_RANGE)),
    )
    return MockSceneConfig(scene="pen", tcp_pose=tcp_pose, tactile=tactile, pen=pen)


def build_card_deck(rng: np.random.Generator) -> MockSceneConfig:
    """A deck on the table, roller A above its near edge and finger B beyond it."""
    tactile = _tactile(rng)
    n_cards = int(rng.integers(DECK_CARDS_RANGE[0], DECK_CARDS_RANGE[1] + 1))
    thickness_m = 0.0003
    size_m = (0.0889, 0.0635)
    jitter = rng.uniform(-DECK_POSITION_JITTER_M, DECK_POSITION_JITTER_M, 2)
    yaw_rad = float(rng.uniform(*DECK_YAW_RANGE_RAD))
    stack_sizes = tuple(
        int(v) for v in rng.integers(STACK_SIZE_RANGE[0], STACK_SIZE_RANGE[1] + 1, n_cards)
    )
    separations = tuple(float(v) for v in rng.uniform(*SEPARATION_RANGE_M, n_cards))
    hand = HandLimits()
    # the deck's near edge 5 mm past the TCP along base x: roller A stays over the deck
    # (35 mm in at the start, 15 mm with the fingers closed), finger B over the table
    tcp_x_m, tcp_y_m = 0.45, 0.0
    deck = CardDeckConfig(
        center_m=(
            tcp_x_m + DECK_NEAR_EDGE_M + size_m[0] / 2 + float(jitter[0]),
            tcp_y_m + float(jitter[1]),
        ),
        yaw_rad=yaw_rad,
        card_size_m=size_m,
        card_thickness_m=thickness_m,
        n_cards=n_cards,
        stack_sizes=stack_sizes,
        separation_distances_m=separations,
        drive_out_distance_m=float(rng.uniform(*DRIVE_OUT_RANGE_M)),
        stack_friction=float(rng.uniform(*STACK_FRICTION_RANGE)),
        single_friction=float(rng.uniform(*SINGLE_FRICTION_RANGE)),
    )
    deck_top_z_m = n_cards * thickness_m
    tcp_z_m = deck_top_z_m + hand.fingertip_z_m + DECK_CLEARANCE_M
    return MockSceneConfig(
        scene="card_deck",
        tcp_pose=Pose((tcp_x_m, tcp_y_m, tcp_z_m), _DOWN),
        grip_start_m=(DECK_START_GRIP_M, DECK_START_GRIP_M),
        hand=hand,
        tactile=tactile,
        support_stiffness_n_m=float(rng.uniform(*SUPPORT_STIFFNESS_RANGE_N_M)),
        deck=deck,
    )


def _tactile(rng: np.random.Generator) -> TactileConfig:
    return TactileConfig(
        latency_s=float(rng.uniform(*LATENCY_RANGE_S)),
        phase_s=float(rng.uniform(0.0, 1.0 / 30.0)),
        force_noise_n=float(rng.uniform(*FORCE_NOISE_RANGE_N)),
        shear_noise_n=float(rng.uniform(*SHEAR_NOISE_RANGE_N)),
        noise_seed=int(rng.integers(0, 2**31 - 1)),
    )


def _jittered(rng: np.random.Generator, position_m: tuple[float, float, float]) -> Pose:
    jitter = rng.uniform(-TCP_JITTER_M, TCP_JITTER_M, 3)
    return Pose(tuple(float(p + j) for p, j in zip(position_m, jitter, strict=True)), _DOWN)


SCENES = (
    Scene(
        "empty",
        "No object: the hand in free space above the table (TCP start jittered +-5 mm).",
        builders={"mock": build_empty},
    ),
    Scene(
        "pen",
        "A pen between the open fingers on a stand: radius 4-6 mm, centre +-1 mm off the"
        " mid-plane, roller friction 0.6-1.0; it rolls when both rollers grip it.",
        builders={"mock": build_pen},
    ),
    Scene(
        "card_deck",
        "A deck of 10-20 cards on the table (position +-5 mm, yaw +-5 deg), roller A 20 mm"
        " above its near edge. Rolling A drags the top 2-4 cards together until the top"
        " card has moved 4-12 mm, then one card separates (shear jumps: friction 0.10-0.20"
        " -> 0.55-0.80); 20-30 mm more drives it out and drops it.",
        builders={"mock": build_card_deck},
    ),
)
