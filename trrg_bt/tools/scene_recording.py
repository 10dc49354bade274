"""The 3-D part of a rerun recording: the world's solids under `scene/`, their poses every
tick, and the contacts with their forces, on the run's timelines.

Shapes are logged once (static); a moving solid gets a `Transform3D` whenever its pose
has changed, buffered and sent as columns like the recorder's scalars. Contacts are
`scene/contacts` points with `scene/contacts/forces` arrows, `FORCE_SCALE_M_PER_N` long
per newton.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trrg_bt.hal.scene_view import SceneView, Shape

SCENE_ROOT = "scene"
FORCE_SCALE_M_PER_N = 0.005  # a 2 N contact force draws as a 10 mm arrow
POSE_TOLERANCE = 1e-7  # m, and quaternion components: smaller changes are not logged
FLUSH_EVERY_TICKS = 50  # poses sent in columns this often, so a viewer reading the file
# while it loads places the solids soon after their shapes


class SceneRecording:
    def __init__(self, rr: Any, stream: Any, view: SceneView):
        self._rr, self._stream, self._view = rr, stream, view
        self._shapes = list(view.shapes())
        self._entities = [f"{SCENE_ROOT}/{shape.name}" for shape in self._shapes]
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._rows: list[tuple[int, float, np.ndarray, np.ndarray, np.ndarray]] = []

    def start(self) -> None:
        """The shapes, once; the fixed ones placed for good."""
        stream, rr = self._stream, self._rr
        stream.log(SCENE_ROOT, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        positions, quaternions = self._view.poses()
        for index, (shape, entity) in enumerate(zip(self._shapes, self._entities, strict=True)):
            stream.log(entity, _archetype(rr, shape), static=True)
            if not shape.moves:
                transform = rr.Transform3D(
                    translation=positions[index], quaternion=rr.Quaternion(xyzw=quaternions[index])
                )
                stream.log(entity, transform, static=True)

    def record(self, tick: int, time_s: float) -> None:
        """Poses and contacts now."""
        positions, quaternions = self._view.poses()
        moved = np.array([shape.moves for shape in self._shapes], dtype=bool)
        if self._last is not None:
            moved &= (np.abs(positions - self._last[0]).max(axis=1) > POSE_TOLERANCE) | (
                np.abs(quaternions - self._last[1]).max(axis=1) > POSE_TOLERANCE
            )
        self._last = (positions, quaternions)
        self._rows.append((tick, time_s, moved, positions, quaternions))
        self._log_contacts(tick, time_s)
        if len(self._rows) >= FLUSH_EVERY_TICKS:
            self.flush()

    def flush(self) -> None:
        """Send the buffered poses, one `send_columns` per solid that moved."""
        rr = self._rr
        for index, entity in enumerate(self._entities):
            rows = [row for row in self._rows if row[2][index]]
            if not rows:
                continue
            ticks = np.array([row[0] for row in rows], dtype=np.int64)
            times = np.array([row[1] for row in rows], dtype=np.float64)
            columns = rr.Transform3D.columns(
                translation=np.array([row[3][index] for row in rows]),
                quaternion=np.array([row[4][index] for row in rows]),
            )
            timeline = [
                rr.TimeColumn("tick", sequence=ticks),
                rr.TimeColumn("sim_time", duration=times),
            ]
            self._stream.send_columns(entity, timeline, columns)
        self._rows.clear()

    def _log_contacts(self, tick: int, time_s: float) -> None:
        rr, stream = self._rr, self._stream
        stream.set_time("tick", sequence=tick)
        stream.set_time("sim_time", duration=time_s)
        contacts = self._view.contacts()
        points = np.array([c.position_m for c in contacts]).reshape(-1, 3)
        forces = np.array([c.force_n for c in contacts]).reshape(-1, 3) * FORCE_SCALE_M_PER_N
        stream.log(
            f"{SCENE_ROOT}/contacts", rr.Points3D(points, radii=0.0008, colors=(255, 60, 40))
        )
        stream.log(
            f"{SCENE_ROOT}/contacts/forces",
            rr.Arrows3D(origins=points, vectors=forces, colors=(255, 160, 0)),
        )


def _archetype(rr: Any, shape: Shape) -> Any:
    colour = [round(255 * c) for c in shape.rgba]
    if shape.kind == "mesh":
        return rr.Mesh3D(
            vertex_positions=shape.vertices_m,
            triangle_indices=shape.triangles,
            albedo_factor=colour,
        )
    fill = rr.components.FillMode.Solid
    if shape.kind in ("box", "ellipsoid", "sphere"):
        half = shape.size_m * 3 if shape.kind == "sphere" else shape.size_m
        maker = rr.Boxes3D if shape.kind == "box" else rr.Ellipsoids3D
        return maker(half_sizes=[half], colors=[colour], fill_mode=fill)
    radius, half_length = shape.size_m
    if shape.kind == "capsule":  # rerun's runs from its origin along +z
        return rr.Capsules3D(
            lengths=[2 * half_length],
            radii=[radius],
            translations=[(0.0, 0.0, -half_length)],
            colors=[colour],
            fill_mode=fill,
        )
    return rr.Cylinders3D(
        lengths=[2 * half_length], radii=[radius], colors=[colour], fill_mode=fill
    )
