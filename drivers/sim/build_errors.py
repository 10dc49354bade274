"""A hand's build errors and the pokes on its object, drawn per seed for the task scenes.

No two real hands of this kind are alike (docs/simulator.md, "The imperfect hand", defends
each range): `drawn_build` gives a nominal `HandParams` the errors of one build, and
`draw_pokes` the pushes a finger might give the held object. Each draws from a child
stream of the seed's generator, so a seed's objects are the ones it draws on the nominal
hand.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from trrg_bt.drivers.sim.config import HandParams, Poke

# the hand's build, drawn per seed in every task scene from its own stream (the seed's
# first child generator), so that the objects a seed draws are the nominal hand's; per
# finger unless noted, uniform; docs/simulator.md, "The imperfect hand", defends them
PIVOT_ZERO_ERROR_RANGE_RAD = (-math.radians(2.0), math.radians(2.0))  # five-bar homing
ROLLER_RADIUS_ERROR_RANGE_M = (-0.00015, 0.00015)  # cast gel thickness
ROLLER_MOTION_SCALE_RANGE = (0.985, 1.015)  # true roller turn per encoder-read turn
# base joints: each one's zero is set by closing the fingers until the rollers touch (the
# hardware file's `closed_rad`), which finds the gap between the gels but not where the
# mid-plane is: both zeros shift by the same offset in opposite senses, plus what the
# touch does not repeat; the gels' thickness errors are in the zeros, as they are touched
GRIP_MIDPLANE_ERROR_RANGE_M = (-0.0003, 0.0003)  # per hand
GRIP_TOUCH_REPEAT_RANGE_M = (-0.00005, 0.00005)  # per finger
BACKLASH_RANGE_RAD = (math.radians(0.3), math.radians(1.5))  # one gearbox model: per hand

# pokes on the held object in the pen and planar scenes: a finger's push, drawn per seed
# from the seed's second child generator, in the window where the trees hold and turn it
POKES_PER_RUN = 2
POKE_START_RANGE_S = (3.0, 9.0)
POKE_DURATION_RANGE_S = (0.05, 0.15)
POKE_FORCE_RANGE_N = (0.2, 0.6)  # magnitude; direction uniform over the sphere


def drawn_build(rng: np.random.Generator, hand: HandParams) -> HandParams:
    """`hand` with a build's errors drawn within the ranges above."""
    pivot_rad = pair(rng, PIVOT_ZERO_ERROR_RANGE_RAD)
    radius_m = pair(rng, ROLLER_RADIUS_ERROR_RANGE_M)
    motion_scale = pair(rng, ROLLER_MOTION_SCALE_RANGE)
    midplane_m = uniform(rng, GRIP_MIDPLANE_ERROR_RANGE_M)
    repeat_m = pair(rng, GRIP_TOUCH_REPEAT_RANGE_M)
    # the base joint reads the gel's true surface, but about a mid-plane off by midplane_m
    grip_zero_m = tuple(
        gel_m + sense * midplane_m + touch_m
        for gel_m, sense, touch_m in zip(radius_m, (1.0, -1.0), repeat_m, strict=True)
    )
    return replace(
        hand,
        pivot_zero_error_rad=pivot_rad,
        roller_radius_error_m=radius_m,
        roller_motion_scale=motion_scale,
        grip_zero_error_m=grip_zero_m,
        backlash_rad=uniform(rng, BACKLASH_RANGE_RAD),
    )


def draw_pokes(rng: np.random.Generator, body: str) -> tuple[Poke, ...]:
    """`POKES_PER_RUN` pushes on `body` from the seed's next child stream, by start time."""
    (poke_rng,) = rng.spawn(1)
    pokes = []
    for _ in range(POKES_PER_RUN):
        start_s = uniform(poke_rng, POKE_START_RANGE_S)
        duration_s = uniform(poke_rng, POKE_DURATION_RANGE_S)
        direction = poke_rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        force_n = uniform(poke_rng, POKE_FORCE_RANGE_N) * direction
        pokes.append(Poke(body, start_s, duration_s, tuple(float(f) for f in force_n)))
    return tuple(sorted(pokes, key=lambda poke: poke.start_s))


def pair(rng: np.random.Generator, bounds: tuple[float, float]) -> tuple[float, float]:
    return (uniform(rng, bounds), uniform(rng, bounds))


def uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(*bounds))
