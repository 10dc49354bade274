"""The built-in plugin's node types: each one registered, each parameter and port documented."""

from __future__ import annotations

import pytest

from trrg_bt.plugins.builtin import NODE_TYPES


def test_every_node_type_is_registered_by_the_builtin_plugin(trrg_plugins):
    expected = {
        "grasp", "release", "roll", "stop_rollers", "pivot", "move_linear",
        "rotate_wrist", "wait", "contact_detected", "watch_shear_transient",
        "set_object_twist", "hold_contact_centred", "screw_object", "track_shear",
        "reactive_roller", "trace_cable", "keep_roller_in_place",
        "record_scan", "write_scan", "screw_along_path", "feel_contact_location",
        "centre_pinch",
    }  # fmt: skip
    assert {cls.type_name for cls in NODE_TYPES} == expected
    for name in expected:
        assert trrg_plugins.nodes.entry(name).plugin == "builtin_nodes"


@pytest.mark.parametrize("cls", NODE_TYPES, ids=lambda cls: cls.type_name)
def test_every_node_type_documents_its_parameters_and_ports(cls):
    assert cls.summary() and len(cls.summary()) <= 100
    assert len((cls.__doc__ or "").strip().splitlines()) == 1
    for spec in cls.param_specs():
        assert spec.doc, f"{cls.type_name}.{spec.name} has no doc"
        if spec.kind in ("float", "int") and spec.name not in ("pose",):
            assert spec.unit is not None, f"{cls.type_name}.{spec.name} has no unit suffix"
    for port in (*cls.inputs, *cls.outputs):
        assert port.doc
