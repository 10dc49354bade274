"""Ground truth of a sim run: what really happened, for tests and scoring only.

Behaviours never see it: it is reachable from `SimBackend.ground_truth()`, not from the
devices a run context holds. Contact forces come from `mj_contactForce`; the roller's
true angle (motor side plus backlash) is here, next to the motor angle the HAL reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from trrg_bt.drivers.sim.physics.model import CompiledScene
from trrg_bt.hal.arm import Pose
from trrg_bt.hand_model.limits import FINGERS
from trrg_bt.hand_model.rotations import quat_matrix, rotation_vector

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class FingerTruth:
    """One finger's true state; the first, HAL-visible values are motor-side readings."""

    grip_position_m: float  # base servo position (what the HAL reports)
    grip_actuator_force_n: float  # base servo force, closing positive (what the HAL reports)
    grip_force_limit_n: float  # the current limit in force now, after the ramp
    gel_compression_m: float  # roller head pushed back along the grasp normal
    gel_along_m: float  # roller head pushed along the finger
    pivot_rad: float  # true: the encoder's reading + the pivot's zero error
    motor_angle_rad: float  # gearbox output (what the HAL reports as the roller angle)
    roller_angle_rad: float  # true: gearbox angle + backlash deflection
    roller_velocity_rad_s: float  # true
    contact_normal_force_n: float  # sum over the roller's contacts
    contact_force_n: Vector3  # net contact force on the roller, world frame
    gearbox_angle_rad: float  # true gearbox output (the reading times the motion scale)

    @property
    def backlash_rad(self) -> float:
        """True roller angle minus the true gearbox angle (within +-backlash/2)."""
        return self.roller_angle_rad - self.gearbox_angle_rad


@dataclass(frozen=True)
class BodyTruth:
    """A body's pose and velocity in the world (= arm base) frame."""

    position_m: Vector3
    quat_wxyz: tuple[float, float, float, float]
    linear_velocity_m_s: Vector3
    angular_velocity_rad_s: Vector3

    @property
    def rotation(self) -> np.ndarray:
        return quat_matrix(np.array(self.quat_wxyz))

    @property
    def rotation_rad(self) -> Vector3:
        return tuple(rotation_vector(self.rotation).tolist())


@dataclass(frozen=True)
class ContactTruth:
    """One contact: `force_on_geom2_n` is what geom1 exerts on geom2 (world frame)."""

    geom1: str
    geom2: str
    position_m: Vector3
    normal: Vector3  # from geom1 to geom2
    normal_force_n: float
    force_on_geom2_n: Vector3
    penetration_m: float


@dataclass(frozen=True)
class SimGroundTruth:
    """The world at `time_s`: fingers, objects, contacts, the arm, faults so far."""

    time_s: float
    physics_time_s: float
    scene: str
    tcp_pose: Pose
    fingers: dict[str, FingerTruth]
    objects: dict[str, BodyTruth]
    contacts: tuple[ContactTruth, ...]
    hand_contact_force_n: float  # magnitude of the net contact force on the hand
    protective_stop: bool
    faults: tuple[str, ...]

    def contacts_between(self, a: str, b: str) -> list[ContactTruth]:
        """Contacts between geoms named `a` and `b` (either order); prefixes end in '*'."""
        return [c for c in self.contacts if _pair_matches(c, a, b) or _pair_matches(c, b, a)]


def _pair_matches(contact: ContactTruth, a: str, b: str) -> bool:
    return _name_matches(contact.geom1, a) and _name_matches(contact.geom2, b)


def _name_matches(name: str, pattern: str) -> bool:
    return name.startswith(pattern[:-1]) if pattern.endswith("*") else name == pattern


def read_contacts(scene: CompiledScene, data: mujoco.MjData) -> tuple[ContactTruth, ...]:
    """Every active contact with its force (mj_contactForce), in the world frame."""
    model = scene.model
    wrench = np.zeros(6)
    contacts = []
    for i in range(data.ncon):
        contact = data.contact[i]
        if contact.efc_address < 0:  # excluded or inactive: no force
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        frame = np.asarray(contact.frame).reshape(3, 3)  # rows: normal, tangent 1, tangent 2
        force = frame.T @ wrench[:3]
        contacts.append(
            ContactTruth(
                geom1=_geom_name(model, contact.geom1),
                geom2=_geom_name(model, contact.geom2),
                position_m=tuple(float(v) for v in contact.pos),
                normal=tuple(float(v) for v in frame[0]),
                normal_force_n=float(wrench[0]),
                force_on_geom2_n=tuple(float(v) for v in force),
                penetration_m=max(0.0, -float(contact.dist)),
            )
        )
    return tuple(contacts)


def roller_contact_forces(
    scene: CompiledScene, contacts: tuple[ContactTruth, ...]
) -> dict[str, tuple[float, np.ndarray]]:
    """Per finger: (sum of normal forces, net force vector) on its roller."""
    result = {}
    for name in FINGERS:
        geom = f"{name}_roller"
        normal_n, net = 0.0, np.zeros(3)
        for c in contacts:
            if geom not in (c.geom1, c.geom2):
                continue
            normal_n += c.normal_force_n
            sign = 1.0 if c.geom2 == geom else -1.0
            if c.geom1 == c.geom2 == geom:
                sign = 0.0
            net += sign * np.array(c.force_on_geom2_n)
        result[name] = (normal_n, net)
    return result


def hand_contact_force_n(forces: dict[str, tuple[float, np.ndarray]]) -> float:
    """Magnitude of the net external contact force on the hand (rollers A and B)."""
    net = sum((vector for _, vector in forces.values()), np.zeros(3))
    return float(np.linalg.norm(net))


def hand_contact_force_fast_n(scene: CompiledScene, data: mujoco.MjData) -> float:
    """`hand_contact_force_n` without building records: only the rollers' contacts.

    Runs after every tick (the protective stop), so it stays in numpy where it can.
    """
    if data.ncon == 0:
        return 0.0
    contacts = data.contact
    geoms = contacts.geom
    net = np.zeros(3)
    wrench = np.zeros(6)
    for name in FINGERS:
        roller = scene.fingers[name].roller_geom
        for i in np.flatnonzero((geoms[:, 0] == roller) ^ (geoms[:, 1] == roller)):
            if contacts.efc_address[i] < 0:
                continue
            mujoco.mj_contactForce(scene.model, data, int(i), wrench)
            force = contacts.frame[i].reshape(3, 3).T @ wrench[:3]  # on geom2
            net += force if geoms[i, 1] == roller else -force
    return float(np.linalg.norm(net))


def read_body(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> BodyTruth:
    body = model.body(name).id
    velocity = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
    return BodyTruth(
        position_m=tuple(float(v) for v in data.xpos[body]),
        quat_wxyz=tuple(float(v) for v in data.xquat[body]),
        linear_velocity_m_s=tuple(float(v) for v in velocity[3:]),
        angular_velocity_rad_s=tuple(float(v) for v in velocity[:3]),
    )


def _geom_name(model: mujoco.MjModel, geom: int) -> str:
    if geom < 0:
        return "flex"
    return model.geom(geom).name or f"geom_{geom}"
