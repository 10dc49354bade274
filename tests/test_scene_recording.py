"""The 3-D replay: a simulated run's recording holds every solid of the scene, the moving
ones' poses over time, the contacts with their forces, and the viewer's opening layout."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_recorder import entity_data, rerun_cli

from trrg_bt.drivers.sim.harness import make_sim
from trrg_bt.runtime.launch import LaunchOptions, launch
from trrg_bt.tools.recorder import RerunRecorder

LIFT = """
version: 1
main: t
scene: pen
trees:
  t:
    sequence:
      children:
        - grasp: {force_n: 5.0, timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: [0.0, 0.0, 0.02], speed_m_s: 0.05, timeout_s: 3.0}
"""


@pytest.fixture(scope="module")
def lifted(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("scene")
    tree, path = folder / "lift.yaml", folder / "lift.rrd"
    tree.write_text(LIFT)
    result = launch(LaunchOptions(tree=tree, backend="sim"), [RerunRecorder(path)])
    assert result.outcome == "success", result.message
    return path


def translations(batches) -> list[tuple[float, float, float]]:
    rows = []
    for batch in batches:
        if "Transform3D:translation" in batch.schema.names and "tick" in batch.schema.names:
            ticks = batch.column("tick").to_pylist()
            values = batch.column("Transform3D:translation").to_pylist()
            rows += [(t, tuple(v[0])) for t, v in zip(ticks, values, strict=True)]
    return [value for _, value in sorted(rows)]


def test_every_solid_of_the_scene_is_in_the_recording(lifted):
    shapes = make_sim("pen", 0).scene_view().shapes()
    entities = set(entity_data(lifted))
    assert {f"/scene/{shape.name}" for shape in shapes} <= entities
    assert {"/scene/pen/pen", "/scene/A_roller/A_roller", "/scene/world/table"} <= entities


def test_the_pen_rises_with_the_lift_and_the_table_stays_put(lifted):
    data = entity_data(lifted)
    pen = translations(data["/scene/pen/pen"])
    assert len(pen) > 5
    assert pen[-1][2] - pen[0][2] == pytest.approx(0.02, abs=0.004)
    assert translations(data["/scene/world/table"]) == []  # placed once, static


def test_contacts_are_drawn_with_their_forces_while_the_pen_is_held(lifted):
    data = entity_data(lifted)
    arrows = [
        np.array(row)
        for batch in data["/scene/contacts/forces"]
        if "Arrows3D:vectors" in batch.schema.names
        for row in batch.column("Arrows3D:vectors").to_pylist()
        if row
    ]
    assert arrows, "no contact force was drawn"
    longest_m = max(float(np.linalg.norm(a, axis=1).max()) for a in arrows)
    assert 0.005 < longest_m < 0.2  # 5 mm per newton: a grip of about 5 N per roller


def test_the_file_passes_rerun_verify_and_holds_a_layout(lifted):
    verify = subprocess.run(
        [*rerun_cli(), "rrd", "verify", str(lifted)], capture_output=True, text=True, timeout=120
    )
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run(
        [*rerun_cli(), "rrd", "print", str(lifted)], capture_output=True, text=True, timeout=120
    )
    assert "Blueprint" in printed.stdout + printed.stderr


def test_the_scene_view_gives_each_solid_a_shape_and_a_unit_quaternion():
    view = make_sim("pen", 0).scene_view()
    shapes = {shape.name: shape for shape in view.shapes()}
    assert shapes["pen/pen"].kind == "capsule" and len(shapes["pen/pen"].size_m) == 2
    roller = shapes["A_roller/A_roller"]
    assert roller.kind == "mesh" and roller.triangles.shape[1] == 3
    assert roller.triangles.max() < len(roller.vertices_m)
    assert not shapes["world/table"].moves and roller.moves
    positions, quaternions = view.poses()
    assert positions.shape == (len(shapes), 3) and quaternions.shape == (len(shapes), 4)
    assert np.allclose(np.linalg.norm(quaternions, axis=1), 1.0)


def test_a_backend_without_a_scene_view_records_no_scene(tmp_path):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nmain: t\ntrees:\n  t: {wait: {duration_s: 0.05}}\n")
    path = tmp_path / "mock.rrd"
    launch(LaunchOptions(tree=tree, backend="mock"), [RerunRecorder(path)])
    assert not [e for e in entity_data(path) if e.startswith("/scene")]
