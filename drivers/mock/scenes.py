"""The mock's scenes: `empty`, `pen` and `card_deck`, each randomised by seed.

Every builder takes a seeded RNG and draws, in a fixed order, within the ranges below;
the same seed always gives the same `MockSceneConfig`.
"""

from __future__ import annotations

import math

import numpy as np

from trrg_bt.drivers.mock.config import (
    CardDeckConfig,
    HandLimits,
    MockSceneConfig,
    PenConfig,
    TactileConfig,
)
from trrg_bt.hal.arm import Pose

# Ranges every scene randomises (uniform unless noted).
TCP_JITTER_M = 0.005  # start position, per axis
LATENCY_RANGE_S = (0.015, 0.025)
FORCE_NOISE_RANGE_N = (0.01, 0.03)
SHEAR_NOISE_RANGE_N = (0.005, 0.015)

PEN_RADIUS_RANGE_M = (0.004, 0.006)
PEN_OFFSET_RANGE_M = (-0.001, 0.001)
PEN_FRICTION_RANGE = (0.6, 1.0)

DECK_CARDS_RANGE = (4, 8)  # inclusive
INTERFACE_FRICTION_RANGE = (0.15, 0.22)  # card on card, per interface
SINGLE_FRICTION_RANGE = (0.60, 0.68)  # A's shear / pinch force once only the top card is left
SHEAR_STIFFNESS_RANGE_N_M = (900.0, 1200.0)  # A's gel along its surface
DECK_POSITION_JITTER_M = (0.002, 0.005)  # along the approach (x), across it (y)
DECK_HEIGHT_JITTER_M = 0.001  # the deck's mid-plane from the hand's
SUPPORT_STIFFNESS_RANGE_N_M = (1600.0, 2400.0)

DECK_STAND_HEIGHT_M = 0.06  # the cards lie on a stand this high; roller A hangs below them
DECK_OVERHANG_M = 0.036  # the cards' near edge sticks out over the stand's edge by this
DECK_START_GRIP_M = 0.01  # both fingers: a 20 mm gap round the deck's edge
DECK_APPROACH_M = 0.037  # reaching this far along +x puts the rollers' contact line ...
DECK_PINCH_INSET_M = 0.007  # ... this deep past the cards' edge
DECK_ROLLERS_X_M = 0.45  # the rollers' contact line, base x, at the start

_DOWN = (math.pi, 0.0, 0.0)  # tool z pointing at the table
_ON_ITS_SIDE = (0.0, math.pi / 2, 0.0)  # tool z (fingers) along +x, tool x (finger A) down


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
    """A deck on a stand, its near edge overhanging; the hand lies on its side facing it.

    Finger A is below the cards and B above, the deck's edge in the 20 mm gap between
    the rollers, `DECK_APPROACH_M` short of having it `DECK_PINCH_INSET_M` deep between
    them. Interface frictions are drawn per interface; if the one under the top card came
    out the weakest (the whole stack below the top card would slip as one group and the
    top card be alone within ~0.27 s of rolling, inside the tree's settle window), it
    trades values with a random other interface, so at least two groups peel off.
    """
    tactile = _tactile(rng)
    hand = HandLimits()
    n_cards = int(rng.integers(DECK_CARDS_RANGE[0], DECK_CARDS_RANGE[1] + 1))
    frictions = [float(v) for v in rng.uniform(*INTERFACE_FRICTION_RANGE, n_cards - 1)]
    swap = int(rng.integers(0, max(1, n_cards - 2)))
    top = n_cards - 2  # the interface under the top card
    if n_cards >= 3 and min(range(n_cards - 1), key=frictions.__getitem__) == top:
        frictions[top], frictions[swap] = frictions[swap], frictions[top]
    jitter_x_m = float(rng.uniform(-DECK_POSITION_JITTER_M[0], DECK_POSITION_JITTER_M[0]))
    jitter_y_m = float(rng.uniform(-DECK_POSITION_JITTER_M[1], DECK_POSITION_JITTER_M[1]))
    jitter_z_m = float(rng.uniform(-DECK_HEIGHT_JITTER_M, DECK_HEIGHT_JITTER_M))
    thickness_m = CardDeckConfig().card_thickness_m
    mid_z_m = DECK_STAND_HEIGHT_M + n_cards * thickness_m / 2
    deck = CardDeckConfig(
        n_cards=n_cards,
        edge_x_m=DECK_ROLLERS_X_M + DECK_APPROACH_M - DECK_PINCH_INSET_M + jitter_x_m,
        center_y_m=jitter_y_m,
        mid_z_m=mid_z_m + jitter_z_m,
        card_thickness_m=thickness_m,
        overhang_m=DECK_OVERHANG_M,
        interface_frictions=tuple(frictions),
        single_friction=float(rng.uniform(*SINGLE_FRICTION_RANGE)),
        shear_stiffness_n_m=float(rng.uniform(*SHEAR_STIFFNESS_RANGE_N_M)),
    )
    # on its side the tool z axis is base +x: the TCP sits behind the contact line
    tcp_m = (DECK_ROLLERS_X_M - hand.roller_center_z_m, 0.0, mid_z_m)
    return MockSceneConfig(
        scene="card_deck",
        tcp_pose=Pose(tcp_m, _ON_ITS_SIDE),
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
