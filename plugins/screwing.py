"""Screwing a grasped object along a path by rolling (paper, Fig. 6B): `screw_object`
follows waypoints along the rollers' axes with a chosen pitch, tracking the object by
forward kinematics from the rollers' measured motion; `screw_along_path` does the same
through points in the plane of the rollers' axes and the fingers, and may hold the turn it
makes at the commanded one from the rotation felt by touch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from py_trees.common import Status

from trrg_bt.hal.hand import HandState
from trrg_bt.hand_model.contact_kinematics import FingerContact, ObjectTwist
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.trajectory import PlanePath, WaypointPath
from trrg_bt.lazy_import import lazy_module
from trrg_bt.plugins.base import HAND_STATE, hand_state
from trrg_bt.plugins.object_motion import (
    RATE_SCALE_RANGE,
    ROTATION_FROM_CHOICES,
    TACTILE_PORTS,
    FeltRotation,
    ObjectMotion,
    base_joint_half_width_m,
    felt_frames,
    felt_indentation_m,
)
from trrg_bt.tree.node import Port
from trrg_bt.tree.params import ParamValueError, param

np = lazy_module("numpy")

PIVOT_SETTLED_RAD = math.radians(3.0)  # screw_along_path rolls once its pivots are this near
PIVOT_WAIT_MAX_S = 1.0  # ... or after this long (a pivot that cannot get there)


class ScrewObject(ObjectMotion):
    """Screw the object along the rollers' axes through waypoints, tracking where it has got."""

    type_name = "screw_object"

    @dataclass(frozen=True)
    class Params:
        waypoints_m: tuple[float, ...] = param(
            "positions to visit along frame O's y, from where the object is at the start"
        )
        pitch_m_per_rad: float = param(
            "advance per radian of turn about y (crossed rollers: half-width x tan(pivot));"
            " .inf slides without turning",
            range=(0.0, math.inf),
        )
        speed_m_s: float = param("speed along the path", 0.005, range=(0.0, 0.05))
        use_touch: bool = param(
            "track the object from the rollers' measured motion, with the felt contacts"
            " giving the rolling radii and the half-width; false: the open-loop twin, which"
            " only counts on the commanded motion",
            True,
        )
        position_gain_1_s: float = param(
            "correcting speed per metre the tracked position is off the path",
            3.0,
            range=(0.0, 50.0),
        )
        max_correction_m_s: float = param("largest correcting speed", 0.005, range=(0.0, 0.05))
        lost_after_s: float = param(
            "FAILURE when neither roller has felt contact for this long", 0.3, range=(0.0, None)
        )

        def __post_init__(self) -> None:
            if not self.waypoints_m:
                raise ParamValueError("waypoints_m needs at least one position")
            check_screw(self.pitch_m_per_rad, self.speed_m_s)

    inputs = (HAND_STATE, TACTILE_PORTS["A"], TACTILE_PORTS["B"])
    outputs = (
        Port(
            "position_m",
            "where the object has got along frame O's y, from the start (m)",
            "/object/position_m",
        ),
    )
    path: WaypointPath
    position_m: float
    last_contact_s: float
    commanded_m_s: float

    def start(self) -> None:
        super().start()
        p = self.params
        self.path = WaypointPath.through(p.waypoints_m, p.speed_m_s)
        self.position_m = 0.0
        self.commanded_m_s = 0.0
        self.last_contact_s = 0.0

    def felt_contacts(self, state: HandState) -> dict[str, FingerContact] | None:
        """Both contacts with the half-width (base joints plus indentation) and the felt
        latitudes; None if neither roller feels the object."""
        frames = felt_frames(self)
        if not frames:
            return None
        depth_m = float(np.mean([felt_indentation_m(f) for f in frames.values()]))
        d_m = base_joint_half_width_m(state) + depth_m
        roller = self.kinematics.geometry
        u_max = roller.u_max
        latitudes = {
            f: max(-u_max, min(u_max, frame.contact_centroid_mm[0] / 1000.0 / roller.r0_m))
            for f, frame in frames.items()
        }
        mean_u = float(np.mean(list(latitudes.values())))
        return {f: FingerContact(d_m, latitudes.get(f, mean_u)) for f in FINGERS}

    def track(self, state: HandState, now_s: float, dt_s: float) -> dict[str, FingerContact] | None:
        """The contacts to command through, with the object's tracked place moved on by one
        tick (`advance`): from the rollers' measured motion with touch, by dead reckoning on
        the commanded motion without (the open-loop twin). None once neither roller has felt
        the object for `lost_after_s` (the message set)."""
        p = self.params
        blind = {f: FingerContact(base_joint_half_width_m(state)) for f in FINGERS}
        if not p.use_touch:
            self.advance(None, dt_s)
            return blind
        contacts = self.felt_contacts(state)
        if contacts is None:
            if now_s - self.last_contact_s >= p.lost_after_s:
                self.feedback_message = (
                    f"lost the object: no contact on either roller for {p.lost_after_s:g} s"
                )
                return None
            contacts = blind
        else:
            self.last_contact_s = now_s
        moved = self.kinematics.object_twist(
            {f: state.fingers[f].roller_velocity_rad_s for f in FINGERS},
            {f: state.fingers[f].pivot_rad for f in FINGERS},
            contacts,
        )
        self.advance(np.asarray(moved.linear, float), dt_s)
        return contacts

    def advance(self, linear_m_s: np.ndarray | None, dt_s: float) -> None:
        """Move the tracked place on along y by the measured velocity (frame O), or by the
        commanded one (None)."""
        if linear_m_s is not None:
            self.position_m += float(linear_m_s[1]) * dt_s  # forward kinematics
        else:
            self.position_m += self.commanded_m_s * dt_s  # dead reckoning

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        state = hand_state(self)
        now_s = self.elapsed_s()
        dt_s = 1.0 / self.ctx.rate_hz
        contacts = self.track(state, now_s, dt_s)
        if contacts is None:
            return Status.FAILURE
        self.write("position_m", self.position_m)
        wanted_m = self.path.position_m(now_s)
        speed_m_s = self.path.velocity_m_s(now_s)
        if p.use_touch:
            correction = p.position_gain_1_s * (wanted_m - self.position_m)
            speed_m_s += max(-p.max_correction_m_s, min(p.max_correction_m_s, correction))
        if now_s >= self.path.duration_s:
            self.feedback_message = (
                f"at {self.position_m * 1000:+.1f} mm (last waypoint"
                f" {p.waypoints_m[-1] * 1000:+.1f} mm)"
            )
            return Status.SUCCESS
        try:
            targets = self.kinematics.finger_commands(
                screw_twist(speed_m_s, p.pitch_m_per_rad), contacts, self.pivot_commands_rad
            )
        except ValueError as error:
            self.feedback_message = f"cannot screw the object that way: {error}"
            return Status.FAILURE
        self.commanded_m_s = speed_m_s
        self.send(targets)  # at rest, the controller keeps the pivots where they are
        self.feedback_message = (
            f"at {self.position_m * 1000:+.1f} mm, path at {wanted_m * 1000:+.1f} mm"
        )
        return Status.RUNNING


def check_screw(pitch_m_per_rad: float, speed_m_s: float) -> None:
    """What both screws refuse: a pitch that turns without advancing, a path never followed."""
    if pitch_m_per_rad == 0.0:
        raise ParamValueError(
            "pitch_m_per_rad 0 turns without advancing: use set_object_twist to spin"
        )
    if speed_m_s <= 0.0:
        raise ParamValueError("speed_m_s must be above 0")


def screw_twist(speed_m_s: float, pitch_m_per_rad: float) -> ObjectTwist:
    """Advance along y at `speed_m_s`, turning about y by 1/pitch per metre."""
    if math.isinf(pitch_m_per_rad):
        return ObjectTwist.translation("y", speed_m_s)
    return ObjectTwist.screw("y", speed_m_s / pitch_m_per_rad, pitch_m_per_rad)


# A change of way turns the pivots by as much (a right angle: 90 deg); the rollers wait,
# and the path with them, until both pivots are within `PIVOT_SETTLED_RAD` of their
# targets (for at most `PIVOT_WAIT_MAX_S` a turn), so the object is not rolled the wrong
# way meanwhile.
class ScrewAlongPath(ScrewObject):
    """Screw the object along waypoints in frame O's y-z plane, turning with its way."""

    type_name = "screw_along_path"

    @dataclass(frozen=True)
    class Params:
        waypoints_m: tuple[tuple[float, float], ...] = param(
            "points [y, z] of frame O to visit in straight legs, from where the object is at"
            " the start (y along the rollers' axes, z along the fingers)"
        )
        pitch_m_per_rad: float = param(
            "advance per radian of turn about the way of travel (set by the rollers'"
            " crossing angle); .inf slides without turning",
            range=(0.0, math.inf),
        )
        speed_m_s: float = param("speed along the path", 0.004, range=(0.0, 0.05))
        use_touch: bool = param(
            "track the object from the rollers' measured motion with the felt contacts;"
            " false: dead reckoning on the commanded motion (the open-loop twin)",
            True,
        )
        position_gain_1_s: float = param(
            "correcting speed per metre the tracked position is off the path",
            3.0,
            range=(0.0, 50.0),
        )
        max_correction_m_s: float = param("largest correcting speed", 0.004, range=(0.0, 0.05))
        lost_after_s: float = param(
            "FAILURE when neither roller has felt contact for this long", 0.3, range=(0.0, None)
        )
        rotation_from: str = param(
            "what the object's turn is taken from: 'rigid', the no-slip map (the turn"
            " commanded is the turn made); 'touch', the rotation inferred from the felt"
            " contacts' motion (the paper's inference, a ball's curvature from the"
            " half-width), which a loop holds at the commanded turn about the way of travel",
            "rigid",
            choices=ROTATION_FROM_CHOICES,
        )
        turn_gain_1_s: float = param(
            "rotation_from 'touch': how fast the turn is trimmed per unit of relative turn"
            " error (integral gain)",
            0.5,
            range=(0.0, 10.0),
        )

        def __post_init__(self) -> None:
            if not self.waypoints_m:
                raise ParamValueError("waypoints_m needs at least one point [y, z]")
            for point in self.waypoints_m:
                if (
                    not isinstance(point, (list, tuple))
                    or len(point) != 2
                    or not all(
                        isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
                        for c in point
                    )
                ):
                    raise ParamValueError(
                        "waypoints_m: each point is [y, z] in m (two finite numbers),"
                        f" got {point!r}"
                    )
            check_screw(self.pitch_m_per_rad, self.speed_m_s)

    outputs = (
        Port(
            "position_m",
            "where the object has got in frame O's (y, z) plane, from the start (m)",
            "/object/position_m",
        ),
    )
    plane_path: PlanePath
    position_yz_m: np.ndarray
    commanded_yz_m_s: np.ndarray
    waited_s: float  # the time the path was held for the pivots, in all
    waiting_s: float  # ... and for the turn under way
    felt_rotation: FeltRotation
    turn_scale: float  # rotation_from 'touch': the factor on the commanded turn

    def start(self) -> None:
        ObjectMotion.start(self)
        p = self.params
        self.plane_path = PlanePath.through(p.waypoints_m, p.speed_m_s)
        self.position_yz_m = np.zeros(2)
        self.commanded_yz_m_s = np.zeros(2)
        self.last_contact_s = 0.0
        self.waited_s = 0.0
        self.waiting_s = 0.0
        self.felt_rotation = FeltRotation()
        self.turn_scale = 1.0

    def advance(self, linear_m_s: np.ndarray | None, dt_s: float) -> None:
        """Move the tracked place on in the (y, z) plane."""
        velocity = linear_m_s[1:] if linear_m_s is not None else self.commanded_yz_m_s
        self.position_yz_m = self.position_yz_m + velocity * dt_s

    def update(self) -> Status:
        assert self.ctx is not None
        p = self.params
        state = hand_state(self)
        now_s = self.elapsed_s()
        dt_s = 1.0 / self.ctx.rate_hz
        contacts = self.track(state, now_s, dt_s)
        if contacts is None:
            return Status.FAILURE
        self.write("position_m", tuple(float(c) for c in self.position_yz_m))
        path_s = now_s - self.waited_s
        wanted = np.array(self.plane_path.position_m(path_s))
        path_velocity = np.array(self.plane_path.velocity_m_s(path_s))
        velocity = path_velocity.copy()
        if p.use_touch:
            correction = p.position_gain_1_s * (wanted - self.position_yz_m)
            size = float(np.hypot(*correction))
            if size > p.max_correction_m_s:
                correction *= p.max_correction_m_s / size
            velocity += correction
        if path_s >= self.plane_path.duration_s:
            end = self.plane_path.points_m[-1]
            self.feedback_message = (
                f"at ({self.position_yz_m[0] * 1000:+.1f}, {self.position_yz_m[1] * 1000:+.1f})"
                f" mm (last waypoint ({end[0] * 1000:+.1f}, {end[1] * 1000:+.1f}) mm)"
            )
            return Status.SUCCESS
        if p.use_touch and p.rotation_from == "touch":
            self.trim_turn(state, contacts, path_velocity, dt_s)
        twist = plane_screw_twist(velocity, path_velocity * self.turn_scale, p.pitch_m_per_rad)
        try:
            targets = self.kinematics.finger_commands(twist, contacts, self.pivot_commands_rad)
        except ValueError as error:
            self.feedback_message = f"cannot screw the object that way: {error}"
            return Status.FAILURE
        turning = max(abs(targets[f].pivot_rad - state.fingers[f].pivot_rad) for f in FINGERS)
        if turning > PIVOT_SETTLED_RAD and self.waiting_s < PIVOT_WAIT_MAX_S:
            targets = {f: replace(t, roller_velocity_rad_s=0.0) for f, t in targets.items()}
            self.waited_s += dt_s
            self.waiting_s += dt_s
            velocity = np.zeros(2)
        else:
            self.waiting_s = 0.0
        self.commanded_yz_m_s = velocity
        self.send(targets)
        self.feedback_message = (
            f"at ({self.position_yz_m[0] * 1000:+.1f}, {self.position_yz_m[1] * 1000:+.1f}) mm,"
            f" path at ({wanted[0] * 1000:+.1f}, {wanted[1] * 1000:+.1f}) mm"
        )
        return Status.RUNNING

    def trim_turn(
        self,
        state: HandState,
        contacts: dict[str, FingerContact],
        path_velocity_yz_m_s: np.ndarray,
        dt_s: float,
    ) -> None:
        """Feel the ball's rotation (a sphere of the half-width) and integrate the relative
        error of its turn about the way of travel into `turn_scale`."""
        frames = felt_frames(self)
        if frames:
            d_m = float(np.mean([c.d_m for c in contacts.values()]))
            self.felt_rotation.feel(self.kinematics, state, frames, 1.0 / d_m)
        speed_m_s = float(np.hypot(*path_velocity_yz_m_s))
        felt = self.felt_rotation.rotation_rad_s
        pitch = self.params.pitch_m_per_rad
        if felt is None or speed_m_s == 0.0 or math.isinf(pitch) or self.waiting_s > 0.0:
            return
        way = path_velocity_yz_m_s / speed_m_s
        wanted_rad_s = speed_m_s / pitch
        felt_rad_s = float(felt[1:] @ way)
        error = (wanted_rad_s - felt_rad_s) / wanted_rad_s
        self.turn_scale += self.params.turn_gain_1_s * error * dt_s
        self.turn_scale = min(RATE_SCALE_RANGE[1], max(RATE_SCALE_RANGE[0], self.turn_scale))


def plane_screw_twist(
    velocity_yz_m_s: np.ndarray, path_velocity_yz_m_s: np.ndarray, pitch_m_per_rad: float
) -> ObjectTwist:
    """Move at `velocity_yz_m_s` in frame O's (y, z) plane, turning about the path's way of
    travel by 1/pitch per metre of it (corrections off the path only translate)."""
    linear = (0.0, float(velocity_yz_m_s[0]), float(velocity_yz_m_s[1]))
    if math.isinf(pitch_m_per_rad):
        return ObjectTwist(linear_m_s=linear)
    turn = np.asarray(path_velocity_yz_m_s, float) / pitch_m_per_rad
    return ObjectTwist((0.0, float(turn[0]), float(turn[1])), linear)
