"""Contact kinematics of the roller grasp: object twists <-> finger targets (pure math).

The paper's low-level controller (Fig. 6B, "Control methods for In-Hand Manipulation")
maps a desired object velocity to pivot angles and roller velocities, and closes the
loop by inferring the object's rotation from the sensed contact coordinates. This module
is that map and its inverse, with no devices, no time and no state, so it can be tested
against hand-derived cases. Behaviours use it as the run's `contact_kinematics`
controller, `RollerContactKinematics` (registered by `trrg_bt.plugins.builtin`), which a
plugin may replace.

Conventions (tool frame O; verified in the simulator, tests/test_sim_physics.py):

- x is the grasp axis: finger A on +x, B on -x. The object frame's origin lies on the
  grasp axis and the contacts at p_A = (+d_A, 0, 0), p_B = (-d_B, 0, 0). A twist is
  (angular w, linear v) of the object at that origin, in O's axes.
- At HAL pivot angle th (same sign convention on both fingers) the roller axes are
  a_A = (0, -cos th, -sin th) and a_B = (0, -cos th, +sin th).
- A positive HAL roller velocity w moves the contacting surface at w R_i along
  t_A(th) = (0, sin th, -cos th) and t_B(th) = (0, sin th, +cos th), where
  R_i = RollerGeometry.radius_at(u_i) is the roller radius at the contact's latitude.
- A's pivot turns about +x, B's about -x: A at +w_x and B at -w_x twist the object
  about +x (rotation about the grasp normal is the pivots', not the rollers').
- Grip velocities are rates of the HAL's grip position (roller surface to mid-plane,
  opening positive): moving the object along +x opens A (+v_x) and closes B (-v_x).

No slip at contact i means the object's velocity there, v + w x p_i, equals the roller
surface's: its (y, z) part is w_i R_i t_i(th_i) (nothing along the roller axis) and its
x part is the base joint's motion. Soft-finger contact (torsional friction) ties the
object's spin about x to the pivots.

Approximations, stated once: the contacts are taken on the grasp axis (a contact off the
roller's mid-length only changes R_i here, not the lever arm), and the targets are
instantaneous: when the object also turns about x the rolling directions turn with the
pivots, so a caller re-evaluates the map every tick.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, TypeAlias

from trrg_bt.hand_model.limits import FINGERS, MAX_ROLLER_SPEED_RAD_S, PIVOT_LIMIT_RAD
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.lazy_import import lazy_module

np = lazy_module("numpy")

DEFAULT_GEOMETRY = RollerGeometry()
STILL_M_S = 1e-6  # below this contact speed a finger keeps its pivot and stops rolling

# Finger A sits on +x, B on -x; the same signs give each one's surface direction t_i(th)
# (z part -cos for A, +cos for B), its pivot's sense about x and its grip sense along x.
_SIDE = {"A": 1.0, "B": -1.0}
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

Axis: TypeAlias = "str | Sequence[float] | np.ndarray"  # quoted: numpy loads on use


def _unit_axis(axis: Axis) -> np.ndarray:
    """'x' / 'y' / 'z' (optionally '-y' etc.) or any non-zero 3-vector, normalised."""
    if isinstance(axis, str):
        name = axis.strip().lower()
        sign = -1.0 if name.startswith("-") else 1.0
        name = name.lstrip("+-")
        if name not in _AXES:
            raise ValueError(f"axis must be 'x', 'y', 'z' or a 3-vector, got {axis!r}")
        return sign * np.array(_AXES[name])
    vector = np.asarray(axis, dtype=float)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"axis must be 'x', 'y', 'z' or a finite 3-vector, got {axis!r}")
    norm = float(np.linalg.norm(vector))
    if norm < 1e-12:
        raise ValueError("axis must not be the zero vector")
    return vector / norm


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _vector3(name: str, value: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return (float(array[0]), float(array[1]), float(array[2]))


def _per_finger(name: str, values: Mapping[str, object]) -> None:
    missing = [f for f in FINGERS if f not in values]
    extra = [f for f in values if f not in FINGERS]
    if missing or extra:
        raise ValueError(
            f"{name} needs exactly the fingers {', '.join(FINGERS)}"
            + (f"; missing {', '.join(missing)}" if missing else "")
            + (f"; unknown {', '.join(map(str, extra))}" if extra else "")
        )


# --- the object's motion -------------------------------------------------------------
@dataclass(frozen=True)
class ObjectTwist:
    """The object's velocity in frame O: rotation (rad/s) and the velocity (m/s) of the
    object-frame origin on the grasp axis. Fig. 3 B-F's motions have constructors."""

    angular_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    linear_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "angular_rad_s", _vector3("angular_rad_s", self.angular_rad_s))
        object.__setattr__(self, "linear_m_s", _vector3("linear_m_s", self.linear_m_s))

    @classmethod
    def rotation(cls, axis: Axis, rate_rad_s: float) -> ObjectTwist:
        """Turn about an axis through the object-frame origin (Fig. 3B: X_O; C: Z_O;
        D: Y_O, the pen spin)."""
        return cls(angular_rad_s=_finite("rate_rad_s", rate_rad_s) * _unit_axis(axis))

    @classmethod
    def translation(cls, axis: Axis, speed_m_s: float) -> ObjectTwist:
        """Move along an axis without turning (Fig. 3C: Y_O; D: Z_O; E: X_O)."""
        return cls(linear_m_s=_finite("speed_m_s", speed_m_s) * _unit_axis(axis))

    @classmethod
    def screw(
        cls,
        axis: Axis = "y",
        rate_rad_s: float = 0.0,
        pitch_m_per_rad: float = 0.0,
        *,
        speed_m_s: float | None = None,
    ) -> ObjectTwist:
        """Turn at `rate_rad_s` about `axis` while advancing `pitch_m_per_rad` along it per
        radian (Fig. 3F; crossed rollers give pitch d tan(th) about Y_O).

        Pitch 0 is a pure rotation. An infinite pitch is a pure translation, which a rate
        cannot express: give it as `speed_m_s` (and no rate). A negative pitch is a
        left-handed screw.
        """
        unit = _unit_axis(axis)
        rate = _finite("rate_rad_s", rate_rad_s)
        pitch = float(pitch_m_per_rad)
        if math.isnan(pitch):
            raise ValueError("pitch_m_per_rad must be a number or +-inf, got nan")
        if math.isinf(pitch):
            if speed_m_s is None or rate != 0.0:
                raise ValueError(
                    "an infinite pitch is a pure translation: give speed_m_s, and rate_rad_s 0"
                )
            return cls(linear_m_s=_finite("speed_m_s", speed_m_s) * unit)
        if speed_m_s is not None:
            raise ValueError("speed_m_s is only for an infinite pitch (it is rate x pitch)")
        return cls(angular_rad_s=rate * unit, linear_m_s=rate * pitch * unit)

    @property
    def angular(self) -> np.ndarray:
        return np.array(self.angular_rad_s)

    @property
    def linear(self) -> np.ndarray:
        return np.array(self.linear_m_s)

    @property
    def pitch_m_per_rad(self) -> float:
        """w.v / |w|^2 (inf for a pure translation, nan for no motion at all)."""
        w, v = self.angular, self.linear
        ww = float(w @ w)
        if ww == 0.0:
            return math.inf if float(v @ v) > 0.0 else math.nan
        return float(w @ v) / ww

    def __add__(self, other: ObjectTwist) -> ObjectTwist:
        if not isinstance(other, ObjectTwist):
            return NotImplemented
        return ObjectTwist(self.angular + other.angular, self.linear + other.linear)


# --- per finger ------------------------------------------------------------------------
@dataclass(frozen=True)
class FingerContact:
    """Where one roller touches the object.

    d_m: distance (m) from the object-frame origin to the contact along the grasp axis
        (the object's half-width or radius there); u_rad: the contact's latitude on the
        roller (the sensed contact's u), which sets the rolling radius; indentation_m: how
        deep the object presses into the gel there, which the rolling radius loses (the
        pressed gel's surface turns with the roller that much nearer its axis; 0: the
        roller taken as rigid).
    """

    d_m: float
    u_rad: float = 0.0
    indentation_m: float = 0.0

    def __post_init__(self) -> None:
        d = _finite("d_m", self.d_m)
        if d < 0:
            raise ValueError(f"d_m is a distance (object half-width), got {d}")
        _finite("u_rad", self.u_rad)
        if _finite("indentation_m", self.indentation_m) < 0:
            raise ValueError(f"indentation_m is a depth into the gel, got {self.indentation_m}")


@dataclass(frozen=True)
class FingerTargets:
    """One finger's share of an object twist.

    pivot_rad: the pivot angle that points the rolling direction (within the HAL's
        +-PIVOT_LIMIT_RAD); roll only once the pivot has got there.
    roller_velocity_rad_s: HAL roller velocity.
    pivot_rate_rad_s: pivot rate (HAL sense) that twists the object about the grasp axis.
    grip_velocity_m_s: rate of the HAL grip position (opening positive).
    """

    pivot_rad: float
    roller_velocity_rad_s: float
    pivot_rate_rad_s: float = 0.0
    grip_velocity_m_s: float = 0.0


def roller_axis(finger: str, pivot_rad: float) -> np.ndarray:
    """a_i(th): the HAL-positive rolling axis of `finger` at pivot `pivot_rad`, frame O."""
    side = _side(finger)
    return np.array([0.0, -math.cos(pivot_rad), -side * math.sin(pivot_rad)])


def surface_direction(finger: str, pivot_rad: float) -> np.ndarray:
    """t_i(th): where a positive roller velocity moves the contacting surface, frame O."""
    side = _side(finger)
    return np.array([0.0, math.sin(pivot_rad), -side * math.cos(pivot_rad)])


def contact_point(finger: str, contact: FingerContact) -> np.ndarray:
    """p_i: the contact's position from the object-frame origin (on the grasp axis)."""
    return np.array([_side(finger) * contact.d_m, 0.0, 0.0])


def rolling_radius_m(contact: FingerContact, geometry: RollerGeometry = DEFAULT_GEOMETRY) -> float:
    """R_i: the roller's radius at the contact latitude (20 mm at mid-length), less the
    gel's indentation there."""
    if abs(contact.u_rad) > geometry.u_max + 1e-9:
        raise ValueError(
            f"contact latitude u_rad={contact.u_rad:.4f} is off the roller "
            f"(|u| <= {geometry.u_max:.4f})"
        )
    radius = float(geometry.radius_at(contact.u_rad)) - contact.indentation_m
    if radius <= 0.0:
        raise ValueError(f"an indentation of {contact.indentation_m} m is deeper than the roller")
    return radius


def _side(finger: str) -> float:
    try:
        return _SIDE[finger]
    except KeyError:
        raise ValueError(f"no finger '{finger}': the fingers are A and B") from None


def _check_contacts(contacts: Mapping[str, FingerContact]) -> None:
    _per_finger("contacts", contacts)
    for finger in FINGERS:
        if not isinstance(contacts[finger], FingerContact):
            raise ValueError(f"contacts[{finger!r}] must be a FingerContact")
    if contacts["A"].d_m + contacts["B"].d_m <= 0:
        raise ValueError("the contacts coincide (d_A + d_B = 0): no lever arm between them")


def _pivot_for(
    finger: str, tangential: np.ndarray, current_rad: float
) -> tuple[float, float] | None:
    """(pivot, signed surface speed s) with s t_i(pivot) = `tangential` (y, z), the pivot
    within the HAL limits and nearest `current_rad`; ties go to s >= 0.

    t_i(th + pi) = -t_i(th), so every direction has two pivots mod 2 pi with opposite
    roller signs; within +-90 deg one of them is there (both at exactly +-90 deg).
    """
    a, b = float(tangential[0]), float(tangential[1])
    speed = math.hypot(a, b)
    base = math.atan2(a, -_side(finger) * b)  # s = +speed at this angle
    options = []
    for k in (-2, -1, 0, 1, 2):
        angle = base + k * math.pi
        if abs(angle) <= PIVOT_LIMIT_RAD + 1e-12:
            angle = max(-PIVOT_LIMIT_RAD, min(PIVOT_LIMIT_RAD, angle))
            options.append((angle, speed if k % 2 == 0 else -speed))
    if not options:
        return None
    return min(options, key=lambda o: (round(abs(o[0] - current_rad), 12), o[1] < 0))


# --- inverse map: twist -> finger targets --------------------------------------------
def finger_commands(
    twist: ObjectTwist,
    contacts: Mapping[str, FingerContact],
    current_pivots_rad: Mapping[str, float],
    *,
    geometry: RollerGeometry = DEFAULT_GEOMETRY,
    still_m_s: float = STILL_M_S,
) -> dict[str, FingerTargets]:
    """The finger targets that give the object `twist` without slip at either contact.

    Per finger i the object's velocity at p_i is c = v + w x p_i. Its (y, z) part must be
    the roller surface's, w_i R_i t_i(th_i): th_i points t_i along it (of the two pivots
    mod pi, the one within +-PIVOT_LIMIT_RAD nearest the current pivot, flipping the
    roller's sign) and w_i = +-|c_yz| / R_i. Nothing is left along the roller axis,
    which is normal to t_i in that plane. Its x part is the base joint's (grip velocity
    side_i c_x), and w_x is the pivots' (A at +w_x, B at -w_x). Below `still_m_s` of
    contact speed a finger keeps its current pivot and stops its roller.

    Raises ValueError for non-finite or missing inputs, contacts off the roller, and any
    roller velocity over MAX_ROLLER_SPEED_RAD_S (naming the finger and the excess).
    """
    if not isinstance(twist, ObjectTwist):
        raise ValueError("twist must be an ObjectTwist")
    _check_contacts(contacts)
    _per_finger("current_pivots_rad", current_pivots_rad)
    still = _finite("still_m_s", still_m_s)
    w, v = twist.angular, twist.linear
    targets: dict[str, FingerTargets] = {}
    for finger in FINGERS:
        side = _side(finger)
        current = _finite(f"current_pivots_rad[{finger!r}]", current_pivots_rad[finger])
        radius = rolling_radius_m(contacts[finger], geometry)
        at_contact = v + np.cross(w, contact_point(finger, contacts[finger]))
        tangential = at_contact[1:]
        if float(np.hypot(*tangential)) <= still:
            pivot, roller = current, 0.0
        else:
            chosen = _pivot_for(finger, tangential, current)
            if chosen is None:  # only if PIVOT_LIMIT_RAD < pi / 2
                raise ValueError(f"finger {finger}: no pivot within the limits rolls that way")
            pivot, surface_m_s = chosen
            roller = surface_m_s / radius
        targets[finger] = FingerTargets(
            pivot_rad=pivot,
            roller_velocity_rad_s=roller,
            pivot_rate_rad_s=side * float(w[0]) + 0.0,  # + 0.0: no -0.0
            grip_velocity_m_s=side * float(at_contact[0]) + 0.0,
        )
    worst = max(FINGERS, key=lambda f: abs(targets[f].roller_velocity_rad_s))
    need = abs(targets[worst].roller_velocity_rad_s)
    if need > MAX_ROLLER_SPEED_RAD_S * (1 + 1e-9):  # rounding at the limit is no excess
        raise ValueError(
            f"finger {worst}'s roller would need {need:.3g} rad/s, "
            f"{need - MAX_ROLLER_SPEED_RAD_S:.3g} rad/s over MAX_ROLLER_SPEED_RAD_S "
            f"({MAX_ROLLER_SPEED_RAD_S:g} rad/s): slow the twist by a factor of at least "
            f"{need / MAX_ROLLER_SPEED_RAD_S:.3g}"
        )
    return targets


# --- forward map: finger motion -> twist ---------------------------------------------
def object_twist(
    roller_velocities_rad_s: Mapping[str, float],
    pivots_rad: Mapping[str, float],
    contacts: Mapping[str, FingerContact],
    *,
    pivot_rates_rad_s: Mapping[str, float] | None = None,
    grip_velocities_m_s: Mapping[str, float] | None = None,
    geometry: RollerGeometry = DEFAULT_GEOMETRY,
) -> ObjectTwist:
    """The object twist that rolls without slip on both rollers, least squares.

    Each contact gives three rows, v + w x p_i = w_i R_i t_i(th_i) + x side_i g_i (the
    rollers' surface velocity and the base joint's), and one spin row, w_x = side_i
    (pivot rate). The four (y, z) rows fix v_y, v_z, w_y, w_z exactly; the two x rows
    and the two spin rows are averaged by the least squares (they agree when the fingers
    move consistently). Pivot rates and grip velocities default to zero.
    """
    _check_contacts(contacts)
    _per_finger("roller_velocities_rad_s", roller_velocities_rad_s)
    _per_finger("pivots_rad", pivots_rad)
    rates = pivot_rates_rad_s if pivot_rates_rad_s is not None else dict.fromkeys(FINGERS, 0.0)
    grips = grip_velocities_m_s if grip_velocities_m_s is not None else dict.fromkeys(FINGERS, 0.0)
    _per_finger("pivot_rates_rad_s", rates)
    _per_finger("grip_velocities_m_s", grips)
    rows, rhs = [], []
    for finger in FINGERS:
        side = _side(finger)
        roller = _finite(f"roller_velocities_rad_s[{finger!r}]", roller_velocities_rad_s[finger])
        pivot = _finite(f"pivots_rad[{finger!r}]", pivots_rad[finger])
        rate = _finite(f"pivot_rates_rad_s[{finger!r}]", rates[finger])
        grip = _finite(f"grip_velocities_m_s[{finger!r}]", grips[finger])
        p = contact_point(finger, contacts[finger])
        surface = roller * rolling_radius_m(contacts[finger], geometry)
        target = surface * surface_direction(finger, pivot) + np.array([side * grip, 0.0, 0.0])
        # v + w x p = v - p x w: rows [I | -[p]x] on (v, w)
        skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        rows.append(np.hstack([np.eye(3), -skew]))
        rhs.append(target)
        rows.append(np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]]))
        rhs.append(np.array([side * rate]))
    solution, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return ObjectTwist(angular_rad_s=solution[3:], linear_m_s=solution[:3])


# --- the maps as one controller ---------------------------------------------------------
@dataclass(frozen=True)
class RollerContactKinematics:
    """Both maps above for rollers of `geometry`, as one object: the built-in
    `contact_kinematics` controller (`trrg_bt.plugins.controllers.ContactKinematics`).

    Behaviours reach it through the run's controllers rather than calling the functions,
    so a plugin can put another in its place.
    """

    geometry: RollerGeometry = DEFAULT_GEOMETRY

    @property
    def doc(self) -> str:
        """The line `trrg-nodes` shows for it."""
        g = self.geometry
        return (
            "Object twists in frame O <-> pivot angles and roller speeds (the paper's map,"
            f" after Montana), for rollers of R0 {g.r0_m * 1000:g} mm, D0 {g.d0_m * 1000:g} mm"
        )

    def finger_commands(
        self,
        twist: ObjectTwist,
        contacts: Mapping[str, FingerContact],
        current_pivots_rad: Mapping[str, float],
    ) -> dict[str, FingerTargets]:
        """`finger_commands(twist, contacts, current_pivots_rad)` on these rollers."""
        return finger_commands(twist, contacts, current_pivots_rad, geometry=self.geometry)

    def object_twist(
        self,
        roller_velocities_rad_s: Mapping[str, float],
        pivots_rad: Mapping[str, float],
        contacts: Mapping[str, FingerContact],
    ) -> ObjectTwist:
        """`object_twist(roller_velocities_rad_s, pivots_rad, contacts)` on these rollers."""
        return object_twist(roller_velocities_rad_s, pivots_rad, contacts, geometry=self.geometry)

    def object_rotation(
        self,
        finger: str,
        pivot_rad: float,
        contact_uv_rad: Sequence[float],
        contact_uv_rate_rad_s: Sequence[float],
        roller_velocity_rad_s: float,
        object_curvature_1_m: float | np.ndarray,
    ) -> np.ndarray:
        """`object_rotation_from_touch(...)` on these rollers."""
        return object_rotation_from_touch(
            finger,
            pivot_rad,
            contact_uv_rad,
            contact_uv_rate_rad_s,
            roller_velocity_rad_s,
            object_curvature_1_m,
            geometry=self.geometry,
        )


# --- the paper's per-contact equation -------------------------------------------------
def rotation_psi(psi_rad: float) -> np.ndarray:
    """Montana's R_psi = [[cos, -sin], [-sin, -cos]]: the object's contact frame (z into
    the roller) in the roller's; symmetric and its own inverse."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    return np.array([[c, -s], [-s, -c]])


def object_curvature_in_roller_frame(
    object_curvature_1_m: float | np.ndarray, psi_rad: float
) -> np.ndarray:
    """K~_obj = R_psi K_obj R_psi (1/m). A scalar K_obj means a sphere (k I)."""
    k = np.asarray(object_curvature_1_m, dtype=float)
    k = k * np.eye(2) if k.ndim == 0 else k
    if k.shape != (2, 2) or not np.all(np.isfinite(k)):
        raise ValueError(f"object_curvature_1_m must be a finite scalar or 2 x 2, got {k}")
    r = rotation_psi(_finite("psi_rad", psi_rad))
    return r @ k @ r


def object_rotation_in_contact_frame(
    geometry: RollerGeometry,
    u_rad: float,
    u_dot_sensed_rad_s: Sequence[float] | np.ndarray,
    roller_speed_rad_s: float,
    object_curvature_1_m: float | np.ndarray,
    psi_rad: float = 0.0,
    *,
    relative_to: Literal["hand", "roller"] = "hand",
) -> np.ndarray:
    """(w_x, w_y), rad/s: the object's rotation in the roller's contact frame, from the
    sensed contact motion, by the paper's equation

        [-W_y, W_x]^T = (K + K~_obj) M (u_dot_s - u_dot_r),   K~_obj = R_psi K_obj R_psi

    with K and M the roller's forms at latitude `u_rad` (RollerGeometry.curvature,
    .metric) and the object's curvature form `object_curvature_1_m` (1/m; scalar = sphere)
    at an angle `psi_rad` between the contact frames' x axes (Montana's R_psi).

    Frames and coordinates, resolved as follows:

    - The contact frame: origin at the contact, z the roller's outward normal, x along
      f_u (the meridian: along the roller's length, "longitudinal"), y along f_v (around
      the roller, the "latitudinal" parallel). The paper's K = diag(1/R0, ...) and
      M = diag(R0, ...) put u first, so x pairs with u and y with v. This frame is
      right-handed (f_u x f_v points outward).
    - `u_dot_sensed_rad_s` = (du/dt, dv/dt) of the sensed contact in the patch's stator
      coordinates (z the HAL-positive rolling axis, v = 0 towards the mid-plane, as
      TactileFrame.contact_centroid_uv).
    - Roller speed enters v, not u. The paper writes u_dot_r = [w_r, 0], which with its
      own K and M would put the roller speed along the roller's length (and scale it by
      R0 = 100 mm instead of the 20 mm rolling radius): rolling about the axis changes
      the longitude v, so here u_dot_r = (0, -w_r). The minus sign: f's y is -rho sin v,
      so v runs clockwise about the rolling axis and a material point of a roller turning
      at +w_r has dv/dt = -w_r. u_dot_s - u_dot_r is then the contact's motion over the
      roller's material, the u_dot_f of Montana's equations.
    - Sign of W. In Montana's equations (and Murray-Li-Sastry's) W is the rotation of
      the finger (here the roller) relative to the object, in the finger's contact
      frame; checked from first principles: a ball rolled about +x over the roller moves
      its contact towards -y. The paper calls it "the object's", which holds up to this
      sign, so the object's rotation relative to the roller is -W.
    - relative_to="hand" (default) adds the roller's own spin, w_r along the rolling
      axis, whose contact-frame components are (w_r cos u, 0): the object's rotation
      relative to the hand (stator), what a controller wants. "roller" leaves it out.

    The spin about the normal (w_z) needs the torsion forms and psi_dot and is not given.
    """
    if relative_to not in ("hand", "roller"):
        raise ValueError(f"relative_to must be 'hand' or 'roller', got {relative_to!r}")
    u = _finite("u_rad", u_rad)
    if abs(u) > geometry.u_max + 1e-9:
        raise ValueError(f"u_rad={u:.4f} is off the roller (|u| <= {geometry.u_max:.4f})")
    sensed = np.asarray(u_dot_sensed_rad_s, dtype=float)
    if sensed.shape != (2,) or not np.all(np.isfinite(sensed)):
        raise ValueError(f"u_dot_sensed_rad_s must be 2 finite numbers, got {sensed}")
    roller = _finite("roller_speed_rad_s", roller_speed_rad_s)
    u_dot_roller = np.array([0.0, -roller])
    relative = geometry.curvature(u) + object_curvature_in_roller_frame(
        object_curvature_1_m, psi_rad
    )
    minus_wy, wx = relative @ geometry.metric(u) @ (sensed - u_dot_roller)
    roller_rel_object = np.array([wx, -minus_wy])  # Montana's W
    rotation = -roller_rel_object
    if relative_to == "hand":
        rotation = rotation + np.array([roller * math.cos(u), 0.0])
    return rotation


def object_rotation_from_touch(
    finger: str,
    pivot_rad: float,
    contact_uv_rad: Sequence[float],
    contact_uv_rate_rad_s: Sequence[float],
    roller_velocity_rad_s: float,
    object_curvature_1_m: float | np.ndarray,
    *,
    geometry: RollerGeometry = DEFAULT_GEOMETRY,
) -> np.ndarray:
    """The object's rotation relative to the hand in frame O (rad/s), from one finger's
    sensed contact motion: `object_rotation_in_contact_frame` (the paper's equation, the
    object's contact frame aligned with the roller's, psi = 0) turned from the contact
    frame at (u, v) into frame O through the finger's stator at `pivot_rad`.

    Unlike the rigid map (`object_twist`), which takes the contact on the grasp axis and
    fixed on the roller, this counts the contact's own motion round and along the roller,
    which a non-round object makes as it turns. The spin about the contact normal is not
    observed: the result has no component along it.
    """
    uv = np.asarray(contact_uv_rad, dtype=float)
    if uv.shape != (2,) or not np.all(np.isfinite(uv)):
        raise ValueError(f"contact_uv_rad must be 2 finite numbers, got {uv}")
    u = max(-geometry.u_max, min(geometry.u_max, float(uv[0])))
    v = float(uv[1])
    w_x, w_y = object_rotation_in_contact_frame(
        geometry, u, contact_uv_rate_rad_s, roller_velocity_rad_s, object_curvature_1_m
    )
    side = _side(finger)
    pivot = _finite("pivot_rad", pivot_rad)
    to_mid_plane = np.array([-side, 0.0, 0.0])
    around = surface_direction(finger, pivot)
    axis = roller_axis(finger, pivot)
    frame_x = (
        -math.sin(u) * math.cos(v) * to_mid_plane
        + math.sin(u) * math.sin(v) * around
        + math.cos(u) * axis
    )
    frame_y = -math.sin(v) * to_mid_plane - math.cos(v) * around
    return w_x * frame_x + w_y * frame_y
