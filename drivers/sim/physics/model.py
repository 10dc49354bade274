"""The MJCF of a sim scene: the TRRG hand on a kinematic UR5e flange, a table, the objects.

Generated as text from the config, so every number comes from the paper's dimensions
(roller barrel from `RollerGeometry.mesh()`, R0 = 100 mm, D0 = 80 mm, 56 mm long) or a
documented choice in `HandParams` / `ContactParams`. `compile_scene` returns the MuJoCo
model with the ids the drivers need, looked up once by name.

Per finger the kinematic chain is (names prefixed with the finger, e.g. `A_grip`):

    base   slide `grip` along the grasp axis: the four-bar's effect on the roller path.
           q = grip position (roller surface to mid-plane), 0-80 mm; position actuator
           whose force range is the HAL's grip_force_limit_n (set every step)
    head   slides `gel_normal` (along the grasp axis) and `gel_along` (along the finger):
           springs for the gel and fingertip compliance
    pivot  hinge `pivot` about the grasp normal through the roller centre, +-90 deg
           (joint limit and control range); position actuator; carries the site
           `stator` (the camera's frame, which turns with the pivot but not the roller)
    motor  hinge `motor`: the gearbox output, driven by an `intvelocity` actuator with
           gear 331 (control in motor rad/s), so a zero command holds the angle
    roller hinge `backlash`: the roller on the motor, free within the dead band
           (a +-backlash/2 joint limit); the roller geom is the convex barrel mesh

The flange carries a free joint whose pose and velocity the arm driver prescribes
every step (see arm.py for why not a mocap body).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from trrg_bt.drivers.sim.config import HandParams, SimSceneConfig
from trrg_bt.drivers.sim.physics.objects import fmt, object_mjcf
from trrg_bt.hand_model.limits import (
    FINGERS,
    MAX_GRIP_FORCE_N,
    MAX_GRIP_POSITION_M,
    PIVOT_LIMIT_RAD,
)
from trrg_bt.hand_model.roller_geometry import RollerGeometry

# B is the same hardware as A turned 180 deg about tool z; its roller is wired reversed
# so that both fingers follow the HAL sign convention (see HandParams).
_MOUNT_QUAT = {"A": (1.0, 0.0, 0.0, 0.0), "B": (0.0, 0.0, 0.0, 1.0)}
_ROLLER_SIGN = {"A": 1.0, "B": -1.0}
_ROLLER_FRAME_QUAT = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # z -> -y
# The stator (camera) frame of each roller: z along the HAL-positive rolling axis, x from
# the axis towards the mid-plane (where the sensing patch meets the object).
_STATOR_XYAXES = {"A": (-1.0, 0.0, 0.0, 0.0, 0.0, -1.0), "B": (-1.0, 0.0, 0.0, 0.0, 0.0, 1.0)}
PALM_HALF_SIZE_M = (0.10, 0.04, 0.02)
FLANGE_MASS_KG = 0.4


@dataclass(frozen=True)
class FingerIds:
    """Addresses of one finger's joints (qpos, dof) and actuators in the compiled model."""

    grip_qpos: int
    grip_dof: int
    gel_normal_qpos: int
    gel_along_qpos: int
    pivot_qpos: int
    pivot_dof: int
    motor_qpos: int
    motor_dof: int
    backlash_qpos: int
    backlash_dof: int
    grip_actuator: int
    pivot_actuator: int
    roller_actuator: int
    roller_geom: int
    roller_body: int
    head_body: int
    stator_site: int  # the camera's frame: z the positive rolling axis, x to the mid-plane


@dataclass(frozen=True)
class CompiledScene:
    """A compiled scene: the MuJoCo model, its MJCF and the ids drivers use."""

    model: mujoco.MjModel
    xml: str
    fingers: dict[str, FingerIds]
    arm_qpos: int  # 7 numbers: position, quaternion (w x y z)
    arm_dof: int  # 6 numbers: linear (world), angular (local)
    hand_bodies: frozenset[int]  # bodies that move with the hand (flange included)
    object_bodies: tuple[str, ...]  # reported in ground truth


def scene_mjcf(config: SimSceneConfig) -> str:
    """The whole scene as MJCF text."""
    hand, contact = config.hand, config.contact
    assets, bodies, names = _roller_mesh_assets(hand), [], []
    table_z_m = config.table.top_z_m if config.table is not None else 0.0
    for obj in config.objects:
        part = object_mjcf(obj, table_z_m)
        assets.append(part.assets)
        bodies.append(part.worldbody)
        names += part.bodies
    table = ""
    if config.table is not None:
        table = (
            f'<geom name="table" type="plane" size="1 1 0.01" pos="0 0 {fmt(table_z_m)}"'
            f' friction="{fmt(config.table.friction)}" rgba="0.8 0.75 0.7 1"/>'
        )
    x, y, z = config.tcp_pose.position_m
    quat = _rotvec_quat(config.tcp_pose.rotation_rad)
    return f"""<mujoco model="trrg_{config.scene}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{fmt(contact.timestep_s)}" integrator="{contact.integrator}"
          cone="{contact.cone}" impratio="{fmt(contact.impratio)}"
          iterations="{contact.solver_iterations}" tolerance="{fmt(contact.solver_tolerance)}"
          noslip_iterations="{contact.noslip_iterations}"
          noslip_tolerance="{fmt(contact.noslip_tolerance)}">
    <flag autoreset="disable"/>
  </option>
  <default>
    <geom condim="{contact.condim}" solref="{fmt(*contact.solref)}" solimp="{fmt(*contact.solimp)}"
          friction="1 {fmt(contact.torsional_friction_m)} 0.0001"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
  </default>
  <asset>{"".join(assets)}</asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    {table}
    <body name="flange" pos="{fmt(x, y, z)}" quat="{fmt(*quat)}" gravcomp="1">
      <joint name="arm" type="free" armature="{fmt(hand.arm_armature)}"/>
      <inertial pos="0 0 0.02" mass="{fmt(FLANGE_MASS_KG)}" diaginertia="0.001 0.001 0.001"/>
      <geom class="visual" type="box" size="{fmt(*PALM_HALF_SIZE_M)}"
            pos="0 0 {fmt(PALM_HALF_SIZE_M[2])}" rgba="0.3 0.3 0.3 1"/>
      {"".join(_finger_mjcf(name, hand) for name in FINGERS)}
    </body>
    {"".join(bodies)}
  </worldbody>
  <actuator>{"".join(_finger_actuators(name, hand) for name in FINGERS)}</actuator>
</mujoco>
"""


def compile_scene(config: SimSceneConfig) -> CompiledScene:
    """Compile the scene's MJCF; errors name the scene and MuJoCo's complaint."""
    xml = scene_mjcf(config)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as error:
        raise ValueError(f"sim scene '{config.scene}' does not compile: {error}") from None
    fingers = {name: _finger_ids(model, name) for name in FINGERS}
    arm_joint = model.joint("arm")
    flange = model.body("flange").id
    hand_bodies = frozenset(
        b for b in range(model.nbody) if b == flange or _has_ancestor(model, b, flange)
    )
    names = tuple(name for name in _object_bodies(config) if _body_exists(model, name))
    return CompiledScene(
        model=model,
        xml=xml,
        fingers=fingers,
        arm_qpos=int(arm_joint.qposadr[0]),
        arm_dof=int(arm_joint.dofadr[0]),
        hand_bodies=hand_bodies,
        object_bodies=names,
    )


def _object_bodies(config: SimSceneConfig) -> list[str]:
    table_z_m = config.table.top_z_m if config.table is not None else 0.0
    return [b for obj in config.objects for b in object_mjcf(obj, table_z_m).bodies]


def _roller_mesh_assets(hand: HandParams) -> list[str]:
    """One barrel mesh both rollers share, or one per roller when their gels differ."""
    geometries = {name: hand.roller_geometry(name) for name in FINGERS}
    if len(set(geometries.values())) == 1:
        return [_roller_mesh_asset("roller", hand.roller, hand)]
    return [_roller_mesh_asset(f"{name}_roller", geometries[name], hand) for name in FINGERS]


def _roller_mesh_name(name: str, hand: HandParams) -> str:
    shared = len({hand.roller_geometry(finger) for finger in FINGERS}) == 1
    return "roller" if shared else f"{name}_roller"


def _roller_mesh_asset(mesh: str, geometry: RollerGeometry, hand: HandParams) -> str:
    vertices, faces = geometry.mesh(hand.roller_mesh_n_u, hand.roller_mesh_n_v)
    return (
        f'<mesh name="{mesh}" vertex="{fmt(*vertices.ravel())}"'
        f' face="{" ".join(str(int(i)) for i in faces.ravel())}"/>'
    )


def _finger_mjcf(name: str, hand: HandParams) -> str:
    """One finger in its mount frame (A: the tool frame; B: turned 180 deg about tool z)."""
    r_m = hand.roller_radius_m
    sign = _ROLLER_SIGN[name]
    half_backlash = hand.backlash_rad / 2
    gel = hand.gel_range_m
    link_half_z = hand.roller_center_z_m / 2
    return f"""
      <body name="{name}_base" quat="{fmt(*_MOUNT_QUAT[name])}" gravcomp="1">
        <joint name="{name}_grip" type="slide" axis="1 0 0" range="0 {fmt(MAX_GRIP_POSITION_M)}"
               armature="{fmt(hand.grip_armature_kg)}"/>
        <inertial pos="{fmt(r_m, 0, link_half_z)}" mass="{fmt(hand.finger_mass_kg)}"
                  diaginertia="1e-4 1e-4 1e-5"/>
        <geom class="visual" type="box" size="0.006 0.012 {fmt(link_half_z - 0.02)}"
              pos="{fmt(2 * r_m + 0.008, 0, link_half_z)}" rgba="0.4 0.4 0.45 1"/>
        <body name="{name}_head" pos="{fmt(r_m, 0, hand.roller_center_z_m)}" gravcomp="1">
          <joint name="{name}_gel_normal" type="slide" axis="1 0 0" range="{fmt(-gel, gel)}"
                 stiffness="{fmt(hand.gel_normal_stiffness_n_m)}"
                 damping="{fmt(hand.gel_normal_damping_n_s_m)}"/>
          <joint name="{name}_gel_along" type="slide" axis="0 0 1" range="{fmt(-gel, gel)}"
                 stiffness="{fmt(hand.gel_along_stiffness_n_m)}"
                 damping="{fmt(hand.gel_along_damping_n_s_m)}"/>
          <inertial pos="0 0 0" mass="{fmt(hand.head_mass_kg)}" diaginertia="2e-5 2e-5 2e-5"/>
          <body name="{name}_pivot" gravcomp="1">
            <joint name="{name}_pivot" type="hinge" axis="1 0 0"
                   range="{fmt(-PIVOT_LIMIT_RAD, PIVOT_LIMIT_RAD)}"
                   armature="{fmt(hand.pivot_armature_kg_m2)}"/>
            <inertial pos="0 0 0" mass="0.01" diaginertia="2e-6 2e-6 2e-6"/>
            <site name="{name}_stator" xyaxes="{fmt(*_STATOR_XYAXES[name])}" size="0.002"/>
            <body name="{name}_motor" quat="{fmt(*_ROLLER_FRAME_QUAT)}" gravcomp="1">
              <joint name="{name}_motor" type="hinge" axis="0 0 {fmt(sign)}"
                     armature="{fmt(hand.roller_armature_kg_m2)}"/>
              <inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
              <body name="{name}_roller" gravcomp="1">
                <joint name="{name}_backlash" type="hinge" axis="0 0 {fmt(sign)}"
                       range="{fmt(-half_backlash, half_backlash)}"
                       frictionloss="{fmt(hand.backlash_friction_n_m)}"
                       solreflimit="0.004 1" solimplimit="0.99 0.999 0.0001 0.5 2"/>
                <geom name="{name}_roller" type="mesh" mesh="{_roller_mesh_name(name, hand)}"
                      mass="{fmt(hand.roller_mass_kg)}" friction="{fmt(hand.roller_friction)}"
                      rgba="0.85 0.85 0.8 0.9"/>
              </body>
            </body>
          </body>
        </body>
      </body>"""


def _finger_actuators(name: str, hand: HandParams) -> str:
    gear = hand.roller_gear_ratio
    motor_speed = hand.roller_max_speed_rad_s * gear
    motor_torque = hand.roller_torque_limit_n_m / gear
    return f"""
    <position name="{name}_grip" joint="{name}_grip" kp="{fmt(hand.grip_kp_n_m)}"
              kv="{fmt(hand.grip_kv_n_s_m)}" ctrlrange="{fmt(-0.01, MAX_GRIP_POSITION_M + 0.01)}"
              forcerange="{fmt(-MAX_GRIP_FORCE_N, MAX_GRIP_FORCE_N)}"/>
    <position name="{name}_pivot" joint="{name}_pivot" kp="{fmt(hand.pivot_kp_n_m_rad)}"
              kv="{fmt(hand.pivot_kv_n_m_s_rad)}"
              ctrlrange="{fmt(-PIVOT_LIMIT_RAD, PIVOT_LIMIT_RAD)}"
              forcerange="{fmt(-hand.pivot_torque_limit_n_m, hand.pivot_torque_limit_n_m)}"/>
    <intvelocity name="{name}_roller" joint="{name}_motor" gear="{fmt(gear)}"
                 kp="{fmt(hand.roller_stiffness_n_m_rad / gear**2)}"
                 kv="{fmt(hand.roller_damping_n_m_s_rad / gear**2)}"
                 ctrlrange="{fmt(-motor_speed, motor_speed)}"
                 forcerange="{fmt(-motor_torque, motor_torque)}"/>"""


def _finger_ids(model: mujoco.MjModel, name: str) -> FingerIds:
    def joint(suffix: str):
        return model.joint(f"{name}_{suffix}")

    return FingerIds(
        grip_qpos=int(joint("grip").qposadr[0]),
        grip_dof=int(joint("grip").dofadr[0]),
        gel_normal_qpos=int(joint("gel_normal").qposadr[0]),
        gel_along_qpos=int(joint("gel_along").qposadr[0]),
        pivot_qpos=int(joint("pivot").qposadr[0]),
        pivot_dof=int(joint("pivot").dofadr[0]),
        motor_qpos=int(joint("motor").qposadr[0]),
        motor_dof=int(joint("motor").dofadr[0]),
        backlash_qpos=int(joint("backlash").qposadr[0]),
        backlash_dof=int(joint("backlash").dofadr[0]),
        grip_actuator=model.actuator(f"{name}_grip").id,
        pivot_actuator=model.actuator(f"{name}_pivot").id,
        roller_actuator=model.actuator(f"{name}_roller").id,
        roller_geom=model.geom(f"{name}_roller").id,
        roller_body=model.body(f"{name}_roller").id,
        head_body=model.body(f"{name}_head").id,
        stator_site=model.site(f"{name}_stator").id,
    )


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        body = int(model.body_parentid[body])
        if body == ancestor:
            return True
    return False


def _body_exists(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0


def _rotvec_quat(rotation_rad: tuple[float, float, float]) -> np.ndarray:
    quat = np.zeros(4)
    vector = np.asarray(rotation_rad, dtype=float)
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        quat[0] = 1.0
        return quat
    mujoco.mju_axisAngle2Quat(quat, vector / angle, angle)
    return quat
