"""The MuJoCo scene as the HAL's `SceneView`: every geom drawn in the viewer's groups, its
pose from MuJoCo's data, and the active contacts with their forces."""

from __future__ import annotations

import mujoco
import numpy as np

from trrg_bt.drivers.sim.physics.truth import read_contacts
from trrg_bt.hal.scene_view import ContactMark, Shape

SHOWN_GROUPS = (0, 1, 2)  # MuJoCo's viewer shows these by default: collision, visual, rollers
_G = mujoco.mjtGeom
SHAPES = {  # MuJoCo geom type -> the Shape it is drawn as (height fields and SDFs are not)
    int(_G.mjGEOM_BOX): "box",
    int(_G.mjGEOM_SPHERE): "sphere",
    int(_G.mjGEOM_CAPSULE): "capsule",
    int(_G.mjGEOM_CYLINDER): "cylinder",
    int(_G.mjGEOM_ELLIPSOID): "ellipsoid",
    int(_G.mjGEOM_MESH): "mesh",
    int(_G.mjGEOM_PLANE): "box",  # a thin slab
}
FLOOR_HALF_M = 0.4  # an infinite plane is drawn this far from its origin
FLOOR_THICKNESS_M = 0.001


class MujocoSceneView:
    """Reads `data` as it is when asked: call between steps."""

    def __init__(self, scene, data: mujoco.MjData):
        self._scene, self._data = scene, data
        model = scene.model
        self._geoms = [
            g
            for g in range(model.ngeom)
            if model.geom_group[g] in SHOWN_GROUPS
            and model.geom_rgba[g][3] > 0
            and int(model.geom_type[g]) in SHAPES
        ]
        self._shapes = [_shape(model, g) for g in self._geoms]

    def shapes(self) -> list[Shape]:
        return list(self._shapes)

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        data = self._data
        positions = np.array(data.geom_xpos[self._geoms])
        quaternions = np.empty((len(self._geoms), 4))
        wxyz = np.empty(4)
        for row, g in enumerate(self._geoms):
            mujoco.mju_mat2Quat(wxyz, data.geom_xmat[g])
            quaternions[row] = (wxyz[1], wxyz[2], wxyz[3], wxyz[0])
        return positions, quaternions

    def contacts(self) -> list[ContactMark]:
        return [
            ContactMark(c.position_m, c.force_on_geom2_n)
            for c in read_contacts(self._scene, self._data)
        ]


def _shape(model: mujoco.MjModel, g: int) -> Shape:
    body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]) or "world"
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom_{g}"
    common = {
        "name": f"{body}/{name}",
        "rgba": tuple(float(v) for v in model.geom_rgba[g]),
        "moves": bool(model.body_weldid[model.geom_bodyid[g]] != 0),  # not welded to the world
    }
    size = [float(v) for v in model.geom_size[g]]
    kind = int(model.geom_type[g])
    if kind == int(_G.mjGEOM_MESH):
        mesh = model.geom_dataid[g]
        first, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        face, faces = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        return Shape(
            kind="mesh",
            vertices_m=np.array(model.mesh_vert[first : first + count]),
            triangles=np.array(model.mesh_face[face : face + faces]),
            **common,
        )
    if kind == int(_G.mjGEOM_PLANE):
        half = [s if s > 0 else FLOOR_HALF_M for s in size[:2]]
        return Shape(kind="box", size_m=(*half, FLOOR_THICKNESS_M / 2), **common)
    dims = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2, "ellipsoid": 3}[SHAPES[kind]]
    return Shape(kind=SHAPES[kind], size_m=tuple(size[:dims]), **common)
