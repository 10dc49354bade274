"""The generated MJCF: the paper's dimensions, DESIGN.md's contact settings, the joint chain."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from trrg_bt.drivers.sim.config import PenConfig, SimSceneConfig
from trrg_bt.drivers.sim.harness import make_sim
from trrg_bt.drivers.sim.physics.model import compile_scene, scene_mjcf
from trrg_bt.hand_model.limits import MAX_GRIP_FORCE_N, MAX_GRIP_POSITION_M, PIVOT_LIMIT_RAD
from trrg_bt.hand_model.roller_geometry import RollerGeometry


@pytest.fixture(scope="module")
def compiled():
    return compile_scene(SimSceneConfig(objects=(PenConfig(),)))


def test_options_are_the_measured_contact_settings(compiled):
    model = compiled.model
    assert model.opt.timestep == 0.001
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.impratio == 10.0
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for geom in ("A_roller", "B_roller", "pen", "table"):
        g = model.geom(geom)
        assert g.condim[0] == 4
        np.testing.assert_allclose(g.solref, [0.004, 1.0])
        np.testing.assert_allclose(g.solimp, [0.99, 0.999, 0.0001, 0.5, 2.0])


def test_roller_is_the_papers_barrel_as_a_convex_mesh(compiled):
    model = compiled.model
    geom = model.geom("A_roller")
    assert geom.type[0] == mujoco.mjtGeom.mjGEOM_MESH
    mesh = geom.dataid[0]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    vertices = model.mesh_vert[start : start + count]
    # the mesh frame is the barrel's inertial frame: its axis is the longest extent
    axis = int(np.argmax(np.ptp(vertices, axis=0)))
    radial = np.delete(vertices, axis, axis=1)
    assert np.ptp(vertices[:, axis]) == pytest.approx(0.056, abs=1e-6)  # 56 mm long
    assert np.linalg.norm(radial, axis=1).max() == pytest.approx(0.020, abs=1e-6)  # R0 - D0
    geometry = RollerGeometry()
    end_radius_m = geometry.radius_at(geometry.u_max)
    at_ends = np.abs(np.abs(vertices[:, axis]) - 0.028) < 1e-6
    ring = np.linalg.norm(radial[at_ends], axis=1)
    assert ring.max() == pytest.approx(end_radius_m, abs=1e-6)  # the barrel's 16 mm ends
    assert model.body_mass[compiled.fingers["A"].roller_body] == pytest.approx(0.030)


def test_each_finger_has_its_joints_limits_and_drives(compiled):
    model = compiled.model
    for name in ("A", "B"):
        grip = model.joint(f"{name}_grip")
        assert grip.type[0] == mujoco.mjtJoint.mjJNT_SLIDE
        np.testing.assert_allclose(grip.range, [0.0, MAX_GRIP_POSITION_M])
        assert model.dof_armature[grip.dofadr[0]] > 0  # base joint armature
        pivot = model.joint(f"{name}_pivot")
        assert pivot.limited[0] == 1
        np.testing.assert_allclose(pivot.range, [-PIVOT_LIMIT_RAD, PIVOT_LIMIT_RAD])
        backlash = model.joint(f"{name}_backlash")
        np.testing.assert_allclose(backlash.range, np.radians([-0.25, 0.25]))
        roller = model.actuator(f"{name}_roller")
        assert roller.gear[0] == 331.0
        assert roller.dyntype[0] == mujoco.mjtDyn.mjDYN_INTEGRATOR  # intvelocity
        np.testing.assert_allclose(roller.ctrlrange, [-3310.0, 3310.0])  # 10 rad/s, motor side
        assert roller.forcerange[1] * 331.0 == pytest.approx(0.6)  # N m at the roller
        grip_drive = model.actuator(f"{name}_grip")
        assert grip_drive.forcerange[1] == MAX_GRIP_FORCE_N  # set per step from the command


def _world_axis(backend, joint: str) -> np.ndarray:
    return backend.data.xaxis[backend.model.joint(joint).id].copy()


@pytest.mark.parametrize("pivot_rad", [0.0, 0.5])
def test_joint_axes_follow_the_hal_sign_convention(pivot_rad):
    """Tool down (tool y = world -y): positive roller turns are about tool -y = world +y at
    pivot 0, for both fingers; positive pivots turn about each finger's outward normal."""
    backend = make_sim("empty", ideal_hand=True, pivot_start_rad=(pivot_rad, pivot_rad))
    for finger in ("A", "B"):
        pivot_axis = _world_axis(backend, f"{finger}_pivot")
        outward = 1.0 if finger == "A" else -1.0
        np.testing.assert_allclose(pivot_axis, [outward, 0.0, 0.0], atol=1e-12)
        roller_axis = _world_axis(backend, f"{finger}_motor")
        tilt = outward * pivot_rad  # a turn about the outward normal, seen from world x
        expected = np.array([0.0, math.cos(tilt), math.sin(tilt)])
        np.testing.assert_allclose(roller_axis, expected, atol=1e-9)
        np.testing.assert_allclose(_world_axis(backend, f"{finger}_backlash"), expected, atol=1e-9)


def test_an_object_below_the_table_is_refused_by_name():
    pen = PenConfig(center_m=(0.4, 0.0, 0.003))
    with pytest.raises(ValueError, match="pen_post_0: the object is below the table top"):
        scene_mjcf(SimSceneConfig(objects=(pen,)))


def test_the_mjcf_is_text_that_mujoco_loads_on_its_own(compiled):
    again = mujoco.MjModel.from_xml_string(compiled.xml)
    assert again.nq == compiled.model.nq and again.nu == compiled.model.nu


def test_stator_sites_face_the_mid_plane_along_the_positive_rolling_axis():
    backend = make_sim("empty")
    for finger, outward in (("A", 1.0), ("B", -1.0)):
        site = backend.scene.fingers[finger].stator_site
        frame = backend.data.site_xmat[site].reshape(3, 3)
        np.testing.assert_allclose(frame[:, 0], [-outward, 0.0, 0.0], atol=1e-12)  # x inwards
        np.testing.assert_allclose(frame[:, 2], _world_axis(backend, f"{finger}_motor"), atol=1e-12)
