"""Scripted use of a sim backend through the HAL: common set-ups for tests and benches.

Tests, benches and experiments drive the simulator the way the runner does (read, write,
step) without a tree, with `trrg_bt.hal.tick_loop.tick`: `make_sim` builds a backend for
a scene and seed, `grasp_and_lift` closes on the object and lifts it off its stand.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from trrg_bt.drivers.sim import scenes
from trrg_bt.drivers.sim.backend import SimBackend
from trrg_bt.drivers.sim.config import SimSceneConfig
from trrg_bt.drivers.sim.plugin import SCENE_DOCS
from trrg_bt.hal.arm import Pose
from trrg_bt.hal.backend import BackendOptions
from trrg_bt.hal.tick_loop import TICK_S, tick
from trrg_bt.hand_model.limits import FINGERS


def scene_config(
    scene: str, seed: int = 0, ideal_hand: bool = False, undisturbed: bool = False, **overrides: Any
) -> SimSceneConfig:
    """The sim config of `scene` built from `seed`, with fields replaced by `overrides`;
    `ideal_hand` for the nominal hand (exact kinematics), `undisturbed` without the pokes."""
    if scene not in SCENE_DOCS:
        raise ValueError(f"no sim scene '{scene}'; the scenes are {', '.join(SCENE_DOCS)}")
    config = getattr(scenes, f"build_{scene}")(np.random.default_rng(seed))
    if ideal_hand:
        config = config.ideal_hand()
    if undisturbed:
        config = config.undisturbed()
    return dataclasses.replace(config, **overrides) if overrides else config


def make_sim(
    scene: str = "empty",
    seed: int = 0,
    ideal_hand: bool = False,
    undisturbed: bool = False,
    **overrides: Any,
) -> SimBackend:
    """A started sim backend for `scene` and `seed` (config fields replaced by `overrides`;
    `ideal_hand` and `undisturbed` as in `scene_config`)."""
    config = scene_config(scene, seed, ideal_hand, undisturbed, **overrides)
    backend = SimBackend(BackendOptions(seed=seed, scene=scene, scene_config=config))
    backend.start()
    return backend


def move_by(backend: SimBackend, offset_m: tuple[float, float, float], speed_m_s: float = 0.1):
    """Move the TCP by `offset_m` (base frame) and tick until the arm has stopped."""
    arm = backend.devices.arm
    pose = arm.read().tcp_pose
    target = tuple(p + o for p, o in zip(pose.position_m, offset_m, strict=True))
    arm.move_linear(Pose(target, pose.rotation_rad), speed_m_s, 1.0)
    tick(backend, TICK_S)
    for _ in range(round(10.0 / TICK_S)):
        if not arm.read().moving:
            return
        tick(backend, TICK_S)
    raise RuntimeError(f"the arm did not reach {target} within 10 s")


def grasp(backend: SimBackend, force_n: float = 5.0, settle_s: float = 0.6) -> None:
    """Close both fingers on whatever is between them with `force_n`."""
    hand = backend.devices.hand
    hand.read()
    for name in FINGERS:
        hand.finger(name).command_grip(0.0, force_n)
    tick(backend, settle_s)


def grasp_and_lift(backend: SimBackend, force_n: float = 5.0, lift_m: float = 0.02) -> None:
    """Close on the object, then lift it `lift_m` off its posts."""
    grasp(backend, force_n)
    move_by(backend, (0.0, 0.0, lift_m))
    tick(backend, 0.1)
