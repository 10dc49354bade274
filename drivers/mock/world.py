"""The mock's physics: finger joints, the object between the rollers, the table and deck.

Kinematic and exact rather than realistic: joints are rate-limited toward their
commands, contacts are linear springs capped by the force limit, and objects roll
without slip (pen angle = roller angle x R_roller / r_pen; a card moves roller angle x
R_roller). That makes the relations behaviours rely on testable to float precision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trrg_bt.drivers.rate_limit import move_toward
from trrg_bt.hal import (
    FINGERS,
    MAX_GRIP_FORCE_N,
    MAX_GRIP_POSITION_M,
    PIVOT_LIMIT_RAD,
    FingerCommand,
    FingerState,
    HandCommand,
)

from .config import MockSceneConfig, Vector2
from .truth import DeckTruth, PenTruth

SLIP_SPEED_REF_M_S = 0.001  # pen slip speed at which friction is ~fully developed

# card deck phases
RESTING = "resting"  # nothing driven
SLIDING = "sliding"  # the top stack slips along together (low shear)
SINGLE = "single"  # the stack has separated: one card left, pushed against finger B
LIFTED = "lifted"  # cards pinched between the rollers and lifted off the deck


@dataclass(frozen=True)
class FingerContact:
    """What one roller feels, the mock tactile sensor's input.

    The normal force is the grip force plus the table/deck contact; shear opposes the
    roller surface's motion, along the roller's circumference (y).
    """

    normal_force_n: float
    shear_n: Vector2
    roller_angle_rad: float


class _Finger:
    """One finger's joint state (mutable, inside the world only)."""

    def __init__(self, grip_m: float):
        self.grip_m = grip_m
        self.grip_force_n = 0.0
        self.pivot_rad = 0.0
        self.roller_angle_rad = 0.0
        self.roller_velocity_rad_s = 0.0
        self.support_force_n = 0.0
        self.over_deck = False
        self.shear_n: Vector2 = (0.0, 0.0)
        self.servo_failed = False


class HandWorld:
    """The hand and what it touches; advanced by the backend, read by the HAL and sensor."""

    def __init__(self, config: MockSceneConfig):
        self.config = config
        self.limits = config.hand
        self.fingers = {
            name: _Finger(min(max(grip, 0.0), MAX_GRIP_POSITION_M))
            for name, grip in zip(FINGERS, config.grip_start_m, strict=True)
        }
        self.command = HandCommand(
            {n: FingerCommand(grip_position_m=f.grip_m) for n, f in self.fingers.items()}
        )
        self.gap_center_m = config.pen.center_offset_m if config.pen else 0.0
        self.gap_force_n = 0.0  # squeeze on the object between the rollers
        self.pen_angle_rad = 0.0
        self.pen_axial_offset_m = 0.0
        deck = config.deck
        self.cards_on_deck = deck.n_cards if deck else 0
        self.deck_phase = RESTING
        self.drive_m = 0.0
        self.drive_sign = 1.0
        self.cards_held = 0
        self.cards_dropped = 0
        self.separated_at_s: float | None = None

    # --- reading ---------------------------------------------------------------------
    def finger_state(self, name: str) -> FingerState:
        f = self.fingers[name]
        return FingerState(
            grip_position_m=f.grip_m,
            grip_force_n=f.grip_force_n,
            pivot_rad=f.pivot_rad,
            roller_angle_rad=f.roller_angle_rad,
            roller_velocity_rad_s=f.roller_velocity_rad_s,
        )

    def contact(self, name: str) -> FingerContact:
        f = self.fingers[name]
        return FingerContact(f.grip_force_n + f.support_force_n, f.shear_n, f.roller_angle_rad)

    def max_support_force_n(self) -> float:
        return max(f.support_force_n for f in self.fingers.values())

    def holding(self) -> bool:
        """Both fingers press on the object between them."""
        hold_n = self.limits.hold_force_n
        return all(f.grip_force_n >= hold_n for f in self.fingers.values())

    def cards_in_grasp(self) -> int:
        if self.deck_phase == SLIDING:
            return min(self._deck_index_value("stack_sizes"), self.cards_on_deck)
        if self.deck_phase == SINGLE:
            return 1
        if self.deck_phase == LIFTED:
            return self.cards_held
        return 0

    def pen_truth(self) -> PenTruth | None:
        pen = self.config.pen
        if pen is None:
            return None
        return PenTruth(pen.radius_m, self.pen_angle_rad, self.pen_axial_offset_m, self.holding())

    def deck_truth(self) -> DeckTruth | None:
        if self.config.deck is None:
            return None
        return DeckTruth(
            phase=self.deck_phase,
            cards_on_deck=self.cards_on_deck,
            cards_in_grasp=self.cards_in_grasp(),
            cards_held=self.cards_held,
            cards_dropped=self.cards_dropped,
            drive_m=self.drive_m,
            stack_size=self._deck_index_value("stack_sizes"),
            separation_distance_m=self._deck_index_value("separation_distances_m"),
            separated_at_s=self.separated_at_s,
        )

    # --- stepping --------------------------------------------------------------------
    def advance(
        self, dt_s: float, now_s: float, tcp_position_m: np.ndarray, tcp_rotation: np.ndarray
    ) -> None:
        """Move the joints for `dt_s`, then resolve contacts and objects (`now_s` = end)."""
        if dt_s <= 0:
            return
        surface_m = {
            name: self._move_joints(f, self.command.fingers[name], dt_s)
            for name, f in self.fingers.items()
        }
        self._squeeze(dt_s)
        for name, f in self.fingers.items():
            self._support(name, f, tcp_position_m, tcp_rotation)
        if self.config.pen is not None:
            self._roll_pen(surface_m, dt_s)
        if self.config.deck is not None:
            self._drive_deck(surface_m["A"], now_s)

    def _move_joints(self, f: _Finger, cmd: FingerCommand, dt_s: float) -> float:
        """Pivot and roller toward their commands; returns the roller surface travel (m)."""
        pivot_target = min(max(cmd.pivot_rad, -PIVOT_LIMIT_RAD), PIVOT_LIMIT_RAD)
        f.pivot_rad = move_toward(f.pivot_rad, pivot_target, self.limits.pivot_speed_rad_s * dt_s)
        max_speed = self.limits.roller_max_speed_rad_s
        before = f.roller_angle_rad
        if cmd.roller_angle_rad is not None:
            f.roller_angle_rad = move_toward(before, cmd.roller_angle_rad, max_speed * dt_s)
        else:
            speed = min(max(cmd.roller_velocity_rad_s, -max_speed), max_speed)
            f.roller_angle_rad = before + speed * dt_s  # zero command: the angle holds
        delta_rad = f.roller_angle_rad - before
        f.roller_velocity_rad_s = delta_rad / dt_s
        return delta_rad * self.limits.roller_radius_m

    def _gap_object(self) -> tuple[float, float] | None:
        """(width, stiffness) of what is between the rollers, if anything."""
        pen = self.config.pen
        if pen is not None:
            return 2.0 * pen.radius_m, pen.stiffness_n_m
        deck = self.config.deck
        cards = self.cards_in_grasp()
        if deck is not None and cards > 0:  # the driven cards' edges stand up by roller A
            return cards * deck.card_thickness_m, deck.pinch_stiffness_n_m
        return None

    def _squeeze(self, dt_s: float) -> None:
        """Both base joints: rate-limited, stopped by the object, force capped by the limits.

        The object floats along the grasp axis (a pen on a stand, card edges leaning on
        roller A): one finger alone pushes it along; squeezed between both, it presses
        back on each finger with the same force, which the current-limited servos cap at
        the lower of the two limits by letting the weaker finger yield.
        """
        proposed_m, limit_n = {}, {}
        for name, f in self.fingers.items():
            cmd = self.command.fingers[name]
            if f.servo_failed:  # torque off: it stays, and yields to any push
                proposed_m[name], limit_n[name] = f.grip_m, 0.0
                continue
            target_m = min(max(cmd.grip_position_m, 0.0), MAX_GRIP_POSITION_M)
            step_m = self.limits.grip_speed_m_s * dt_s
            proposed_m[name] = move_toward(f.grip_m, target_m, step_m)
            limit_n[name] = min(max(cmd.grip_force_limit_n, 0.0), MAX_GRIP_FORCE_N)
        gap = self._gap_object()
        if gap is not None and self.config.deck is not None and self.gap_force_n == 0.0:
            self.gap_center_m = proposed_m["A"] - gap[0] / 2  # cards lean on roller A
        force_n = 0.0
        a_m, b_m = proposed_m["A"], proposed_m["B"]
        if gap is not None:
            width_m, stiffness_n_m = gap
            if a_m + b_m >= width_m:  # at most one finger touches: it pushes the object
                self.gap_center_m = min(self.gap_center_m, a_m - width_m / 2)
                self.gap_center_m = max(self.gap_center_m, width_m / 2 - b_m)
            else:
                squeeze_m = width_m - (a_m + b_m)
                max_force_n = min(limit_n.values())
                excess_m = max(0.0, squeeze_m - max_force_n / stiffness_n_m)
                if limit_n["A"] == limit_n["B"]:
                    yield_a_m = excess_m / 2
                else:
                    yield_a_m = excess_m if limit_n["A"] < limit_n["B"] else 0.0
                a_m, b_m = a_m + yield_a_m, b_m + excess_m - yield_a_m
                for _ in range(2):  # a finger at full opening passes its yield on
                    if a_m > MAX_GRIP_POSITION_M:
                        a_m, b_m = MAX_GRIP_POSITION_M, b_m + a_m - MAX_GRIP_POSITION_M
                    if b_m > MAX_GRIP_POSITION_M:
                        a_m, b_m = a_m + b_m - MAX_GRIP_POSITION_M, MAX_GRIP_POSITION_M
                force_n = min(max_force_n, stiffness_n_m * max(0.0, width_m - (a_m + b_m)))
                self.gap_center_m = (a_m - b_m) / 2
        self.fingers["A"].grip_m, self.fingers["B"].grip_m = a_m, b_m
        for f in self.fingers.values():
            f.grip_force_n = force_n
        self.gap_force_n = force_n

    def _support(self, name: str, f: _Finger, position_m: np.ndarray, rotation: np.ndarray) -> None:
        """The roller's lowest point against the table or the deck top (a linear spring)."""
        side = 1.0 if name == "A" else -1.0
        offset = np.array([side * (f.grip_m + self.limits.roller_radius_m), 0.0, 0.0])
        offset[2] = self.limits.fingertip_z_m
        point = position_m + rotation @ offset
        f.over_deck = self._over_deck(point[0], point[1])
        top_z = self.config.table_z_m
        if f.over_deck:
            top_z += self.cards_on_deck * self.config.deck.card_thickness_m
        f.support_force_n = self.config.support_stiffness_n_m * max(0.0, float(top_z - point[2]))
        f.shear_n = (0.0, 0.0)

    def _over_deck(self, x_m: float, y_m: float) -> bool:
        deck = self.config.deck
        if deck is None or self.cards_on_deck == 0:
            return False
        dx, dy = x_m - deck.center_m[0], y_m - deck.center_m[1]
        c, s = math.cos(deck.yaw_rad), math.sin(deck.yaw_rad)
        along, across = c * dx + s * dy, -s * dx + c * dy
        return abs(along) <= deck.card_size_m[0] / 2 and abs(across) <= deck.card_size_m[1] / 2

    def _roll_pen(self, surface_m: dict[str, float], dt_s: float) -> None:
        """A held pen rolls with the mean roller surface travel; pivots steer it axially.

        Signs: equal roller angles on A and B roll the pen the same way; if the rollers
        disagree, the pen slips on both and each feels friction shear.
        """
        pen = self.config.pen
        assert pen is not None
        if not self.holding():
            return
        rolled = [surface_m[n] * math.cos(self.fingers[n].pivot_rad) for n in FINGERS]
        axial = [surface_m[n] * math.sin(self.fingers[n].pivot_rad) for n in FINGERS]
        mean_rolled = sum(rolled) / len(rolled)
        self.pen_angle_rad += mean_rolled / pen.radius_m
        self.pen_axial_offset_m += sum(axial) / len(axial)
        for name, f in self.fingers.items():
            slip_m_s = (rolled[FINGERS.index(name)] - mean_rolled) / dt_s
            friction_n = pen.friction * f.grip_force_n
            f.shear_n = (0.0, -friction_n * math.tanh(slip_m_s / SLIP_SPEED_REF_M_S))

    def _drive_deck(self, surface_a_m: float, now_s: float) -> None:
        """Roller A drives the top cards: slip together, separate, drop; pinch to lift."""
        deck = self.config.deck
        assert deck is not None
        a = self.fingers["A"]
        on_deck = a.over_deck and a.support_force_n >= deck.min_drive_force_n
        pinched = self.holding()
        if self.deck_phase in (SLIDING, SINGLE) and not on_deck:
            if pinched:  # lifted off the deck between the rollers
                self.cards_held = self.cards_in_grasp()
                self.cards_on_deck -= self.cards_held
                self.deck_phase = LIFTED
            else:  # the driven cards fall back on the deck
                self.deck_phase = RESTING
            self.drive_m = 0.0
        elif self.deck_phase == LIFTED:
            if not pinched:
                self.cards_dropped += self.cards_held
                self.cards_held = 0
                self.deck_phase = RESTING
        elif on_deck and self.cards_on_deck > 0:
            if surface_a_m != 0.0:
                self.drive_sign = math.copysign(1.0, surface_a_m)
            self.drive_m = max(0.0, self.drive_m + surface_a_m)
            separation_m = self._deck_index_value("separation_distances_m")
            if self.deck_phase == RESTING and self.drive_m > 0.0:
                self.deck_phase = SLIDING
            if self.deck_phase == SLIDING and self.drive_m >= separation_m:
                self.deck_phase = SINGLE
                self.separated_at_s = now_s
            if (
                self.deck_phase == SINGLE
                and self.drive_m >= separation_m + deck.drive_out_distance_m
            ):
                self.cards_on_deck -= 1
                self.cards_dropped += 1
                self.deck_phase = RESTING
                self.drive_m = 0.0
            if self.drive_m == 0.0:
                self.deck_phase = RESTING
        a.shear_n = (
            0.0,
            -self.drive_sign * self._deck_shear_n(a.support_force_n if on_deck else 0),
        )

    def _deck_shear_n(self, normal_n: float) -> float:
        deck = self.config.deck
        assert deck is not None
        if self.deck_phase == SLIDING:
            return deck.stack_friction * normal_n * min(1.0, self.drive_m / deck.shear_ramp_m)
        if self.deck_phase == SINGLE:
            return deck.single_friction * normal_n
        return 0.0

    def _deck_index_value(self, name: str) -> float | int:
        """The current top card's entry of a per-card deck parameter."""
        deck = self.config.deck
        if deck is None:
            return 0
        values = getattr(deck, name)
        index = min(deck.n_cards - self.cards_on_deck, deck.n_cards - 1)
        return values[index]
