"""JSON Schema of the tree format, derived from the node declarations (for editors)."""

from __future__ import annotations

import math
from typing import Any

from trrg_bt.tree.blackboard import REF
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.loader import FORMAT_VERSION, NAME
from trrg_bt.tree.params import ParamSpec

REF_PATTERN = REF.pattern
NAME_PATTERN = NAME.pattern
# a number as a string, with or without a unit ("1e-3", "90 deg/s")
QUANTITY_PATTERN = r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*([A-Za-z][A-Za-z*/^0-9]*)?\s*$"


def tree_schema(catalogue: Catalogue) -> dict[str, Any]:
    """A draft 2020-12 schema for tree files using the catalogue's node types."""
    defs: dict[str, Any] = {}
    node_alternatives = {}
    for name, cls in sorted(catalogue.leaves.items()):
        defs[name] = _body(cls.summary(), cls.param_specs(), _port_names(cls))
        node_alternatives[name] = {"$ref": f"#/$defs/{name}"}
    for name, control in catalogue.controls.items():
        extra = (
            {"children": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/node"}}}
            if control.kind == "composite"
            else {"child": {"$ref": "#/$defs/node"}}
        )
        required = ["children"] if control.kind == "composite" else ["child"]
        defs[name] = _body(control.summary(), control.param_specs(), (), extra, required)
        node_alternatives[name] = {"$ref": f"#/$defs/{name}"}
    defs["subtree"] = {
        "type": "object",
        "description": "insert another tree; ports remap its {keys}",
        "properties": {
            "id": {"type": "string"},
            "name": {"type": "string"},
            "ports": {"type": "object"},
        },
        "required": ["id"],
        "additionalProperties": False,
    }
    node_alternatives["subtree"] = {"$ref": "#/$defs/subtree"}
    defs["node"] = {
        "anyOf": [
            {
                "type": "object",
                "minProperties": 1,
                "maxProperties": 1,
                "properties": node_alternatives,
                "additionalProperties": False,
            },
            {"type": "string", "enum": sorted(catalogue.leaves)},
        ]
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "trrg-bt tree file",
        "type": "object",
        "properties": {
            "version": {"const": FORMAT_VERSION},
            "main": {"type": "string", "description": "id of the tree to run"},
            "description": {"type": "string"},
            "scene": {"type": "string", "description": "scene to run in unless --scene"},
            "scorer": {
                "type": "string",
                "description": "how trrg-trials judges a run's success unless --scorer",
            },
            "imports": {"type": "array", "items": {"type": "string"}},
            "blackboard": {"type": "object", "description": "initial blackboard values"},
            "trees": {"type": "object", "additionalProperties": {"$ref": "#/$defs/node"}},
        },
        "required": ["version", "trees"],
        "additionalProperties": False,
        "$defs": defs,
    }


def _port_names(cls: type) -> tuple[str, ...]:
    return tuple(p.name for p in (*cls.inputs, *cls.outputs))


def _body(
    doc: str,
    specs: tuple[ParamSpec, ...],
    ports: tuple[str, ...],
    extra: dict[str, Any] | None = None,
    required: list[str] | None = None,
) -> dict[str, Any]:
    properties: dict[str, Any] = {"name": {"type": "string", "pattern": NAME_PATTERN}}
    properties.update({spec.name: param_schema(spec) for spec in specs})
    properties.update(
        {
            port: {"type": "string", "pattern": REF_PATTERN, "description": "blackboard key"}
            for port in ports
        }
    )
    properties.update(extra or {})
    return {
        "type": "object",
        "description": doc,
        "properties": properties,
        "required": [s.name for s in specs if s.required] + (required or []),
        "additionalProperties": False,
    }


def param_schema(spec: ParamSpec) -> dict[str, Any]:
    """One parameter: its literal form, or a {key} reference, or a quantity string."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    literal: dict[str, Any]
    if spec.kind in ("float", "int"):
        literal = {"type": "number" if spec.kind == "float" else "integer"}
        if spec.range:
            low, high = spec.range
            if low is not None and math.isfinite(low):
                literal["minimum"] = low
            if high is not None and math.isfinite(high):
                literal["maximum"] = high
    elif spec.kind == "bool":
        literal = {"type": "boolean"}
    elif spec.kind == "str":
        literal = {"type": "string"}
    elif spec.kind == "vector":
        number = {"type": "number"}
        literal = {
            "type": "array",
            "items": {"anyOf": [number, {"type": "string", "pattern": QUANTITY_PATTERN}]},
            "minItems": spec.length,
            "maxItems": spec.length,
        }
    else:
        literal = {"type": "array"}
    if spec.choices is not None:
        literal["enum"] = list(spec.choices)
    alternatives = [literal, {"type": "string", "pattern": REF_PATTERN}]
    if spec.kind in ("float", "int"):
        alternatives.append({"type": "string", "pattern": QUANTITY_PATTERN})
    if spec.optional:
        alternatives.append({"type": "null"})
    schema: dict[str, Any] = {"description": spec.doc + unit, "anyOf": alternatives}
    if not spec.required:
        schema["default"] = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    return schema
