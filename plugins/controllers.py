"""The controllers the built-in behaviours call: their names, what each one is, the built-in ones.

A controller is control law a behaviour uses but does not own: the map from an object
twist to both fingers' targets (the hand's contact kinematics), the loop that pulls a felt
contact back to the middle of the sensing patches. Plugins register controllers by name
with `trrg_register_controllers` (the built-in ones in `trrg_bt.plugins.builtin`) and a
behaviour reaches them as `self.ctx.controllers[name]`, so an outside package can put its
own in place of one, without touching a behaviour, by registering it with
`controllers.replace(name, obj)` (a lab whose rollers have another surface map).

A registered controller is shared by every node and every run that loads it, so it is
either stateless (`contact_kinematics`) or a factory that a node calls for its own state
when it starts (`centring_loop`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

from trrg_bt.errors import did_you_mean
from trrg_bt.hand_model.contact_kinematics import FingerContact, FingerTargets, ObjectTwist
from trrg_bt.hand_model.roller_geometry import RollerGeometry
from trrg_bt.lazy_import import lazy_module
from trrg_bt.tree.node import Action

np = lazy_module("numpy")

CONTACT_KINEMATICS = "contact_kinematics"  # a ContactKinematics
CENTRING_LOOP = "centring_loop"  # a CentringLoopFactory
BUILTIN_CONTROLLERS = (CONTACT_KINEMATICS, CENTRING_LOOP)
BUILTIN_PLUGIN = "builtin_nodes"  # the entry point that registers them


class ContactKinematics(Protocol):
    """Object twists in frame O <-> both fingers' targets, for one hand's rollers.

    The built-in one is `trrg_bt.hand_model.contact_kinematics.RollerContactKinematics`
    for the paper's barrel. A replacement keeps that module's conventions (frame O, the
    HAL's pivot and roller-velocity senses, `roller_axis` and `surface_direction`, which
    behaviours use directly to read the sensing patches) and may change everything that
    depends on the rollers' surface.
    """

    @property
    def geometry(self) -> RollerGeometry:
        """The rollers' surface: a felt contact's latitude `FingerContact.u_rad` is on it."""
        ...

    def finger_commands(
        self,
        twist: ObjectTwist,
        contacts: Mapping[str, FingerContact],
        current_pivots_rad: Mapping[str, float],
    ) -> dict[str, FingerTargets]:
        """Both fingers' targets that give the object `twist` without slip; ValueError,
        saying why, if the rollers cannot (too fast, no pivot rolls that way)."""
        ...

    def object_twist(
        self,
        roller_velocities_rad_s: Mapping[str, float],
        pivots_rad: Mapping[str, float],
        contacts: Mapping[str, FingerContact],
    ) -> ObjectTwist:
        """The object's twist that the rollers' measured motion gives (forward kinematics)."""
        ...

    def object_rotation(
        self,
        finger: str,
        pivot_rad: float,
        contact_uv_rad: Sequence[float],
        contact_uv_rate_rad_s: Sequence[float],
        roller_velocity_rad_s: float,
        object_curvature_1_m: float | np.ndarray,
    ) -> np.ndarray:
        """The object's rotation in frame O (rad/s) from one finger's felt contact moving
        on its patch (the paper's inference, after Montana): what `rotation_from: touch`
        closes its rate loop on."""
        ...


class CentringLoop(Protocol):
    """One node's loop that pulls a felt offset (frame O's y and z, m) back to zero."""

    offset_m: np.ndarray  # the offset last felt, (y, z)

    def feel(self, offset_m: np.ndarray, dt_s: float) -> None:
        """The offset felt this tick, for `dt_s`."""
        ...

    def correction_m_s(self) -> np.ndarray:
        """The object velocity (frame O's y and z) that moves the offset back to zero."""
        ...


class CentringLoopFactory(Protocol):
    """What `centring_loop` is registered as: called by a node when it starts."""

    def __call__(
        self, gain_1_s: float, integral_gain_1_s2: float, max_m_s: float
    ) -> CentringLoop: ...


@dataclass
class PICentringLoop:
    """The built-in centring loop: a proportional-integral velocity, capped at `max_m_s`.

    The integral is clamped where alone it would reach the cap, so it holds against a
    steady walk (gravity, a drifting contact) without winding up past it. The class is
    its own factory.
    """

    doc: ClassVar[str] = (
        "Pulls a felt contact back to the patches' middle: a proportional-integral object"
        " velocity, capped, its integral clamped against wind-up"
    )
    gain_1_s: float
    integral_gain_1_s2: float
    max_m_s: float
    offset_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    offset_integral: np.ndarray = field(default_factory=lambda: np.zeros(2))  # m s

    def feel(self, offset_m: np.ndarray, dt_s: float) -> None:
        """The offset felt this tick, for `dt_s`."""
        self.offset_m = np.asarray(offset_m, float)
        limit = self.max_m_s / max(self.integral_gain_1_s2, 1e-9)
        self.offset_integral = np.clip(self.offset_integral + self.offset_m * dt_s, -limit, limit)

    def correction_m_s(self) -> np.ndarray:
        """The velocity that moves the offset back towards zero."""
        correction = -(
            self.gain_1_s * self.offset_m + self.integral_gain_1_s2 * self.offset_integral
        )
        speed = float(np.hypot(*correction))
        if speed > self.max_m_s:
            correction *= self.max_m_s / speed
        return correction


class MissingControllerError(RuntimeError):
    """A node needs a controller that no loaded plugin registers."""


def require_controllers(node: Action, names: Iterable[str]) -> None:
    """At set-up: every controller in `names` is in the run, or an error naming the node's
    path and the controller (not a KeyError at its first tick)."""
    assert node.ctx is not None, "require_controllers() before setup()"
    loaded = node.ctx.controllers
    for name in names:
        if name not in loaded:
            have = ", ".join(sorted(loaded)) or "none"
            built_in = (
                f"; the built-in one comes with plugin '{BUILTIN_PLUGIN}', so a run without it"
                f" (TRRG_BT_DISABLE_PLUGINS) needs another plugin to register '{name}'"
                if name in BUILTIN_CONTROLLERS
                else ""
            )
            raise MissingControllerError(
                f"{node.path}: '{node.type_name}' needs controller '{name}', which no loaded"
                f" plugin registers{did_you_mean(name, loaded)} (loaded: {have}){built_in}"
            )
