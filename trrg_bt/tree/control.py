"""Control node types (composites and decorators): declared like leaf types, built by the core."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import py_trees

from trrg_bt.tree.params import ParamSpec, param_specs

Build = Callable[[str, Any, list[py_trees.behaviour.Behaviour]], py_trees.behaviour.Behaviour]


@dataclass(frozen=True)
class ControlType:
    """A composite (`children:` list) or decorator (`child:` node) available in YAML."""

    type_name: str
    kind: Literal["composite", "decorator"]
    doc: str
    Params: type
    build: Build  # (name, params, children) -> py_trees node
    key_params: tuple[str, ...] = ()  # parameters naming blackboard keys, scope-resolved
    # parameters that may be given as `{key}`: read from the blackboard each time the node
    # starts, as BT.CPP reads a decorator's input port (the built node's `bind`)
    bound_params: tuple[str, ...] = ()

    def param_specs(self) -> tuple[ParamSpec, ...]:
        return param_specs(self.Params)

    def summary(self) -> str:
        return self.doc


def control_types() -> dict[str, ControlType]:
    """Every composite and decorator, by YAML name."""
    from trrg_bt.tree import composites, decorators

    table = {t.type_name: t for t in (*composites.TYPES, *decorators.TYPES)}
    return dict(sorted(table.items()))
