"""A loaded tree file, before anything is built: its trees as validated node specs, with
where each came from in the YAML, its run settings, and the catalogue of node types the
loader checked them against (`trrg_bt.tree.loader` makes it; `builder` builds it)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from trrg_bt.errors import Location
from trrg_bt.tree.control import ControlType, control_types


@dataclass(frozen=True)
class KeyRef:
    """A `{key}` written in YAML, not yet resolved against a scope."""

    key: str

    @property
    def is_absolute(self) -> bool:
        return self.key.startswith("/")


@dataclass
class NodeSpec:
    """One validated node, before it is turned into a py_trees behaviour."""

    type_name: str
    kind: str  # action | composite | decorator | subtree
    name: str
    path: str
    loc: Location
    params: dict[str, Any] = field(default_factory=dict)  # literal or KeyRef
    ports: dict[str, KeyRef] = field(default_factory=dict)
    children: list[NodeSpec] = field(default_factory=list)
    subtree_id: str | None = None
    subtree_ports: dict[str, Any] = field(default_factory=dict)  # literal or KeyRef


@dataclass
class TreeDef:
    id: str
    root: NodeSpec
    loc: Location


@dataclass
class Document:
    """Every tree reachable from one file, with the file's run settings."""

    path: str
    main: str
    trees: dict[str, TreeDef]
    scene: str | None = None
    blackboard: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    scorer: str | None = None  # what trrg-trials judges runs with unless --scorer
    scorer_loc: Location | None = None  # where the file names it, for errors


class Catalogue:
    """The node types trees may use: plugin leaf types plus the control types."""

    def __init__(self, leaves: Mapping[str, type]):
        self.leaves = dict(leaves)
        self.controls: dict[str, ControlType] = control_types()

    def names(self) -> list[str]:
        return sorted({*self.leaves, *self.controls, "subtree"})
