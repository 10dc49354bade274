"""A tree ready to tick: the py_trees root plus every node's readable path."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import py_trees

from trrg_bt.errors import Location


@dataclass(frozen=True)
class TreeNode:
    """One node of a built tree, in pre-order."""

    path: str  # e.g. "pick/parallel/roll"
    depth: int
    type_name: str
    behaviour: py_trees.behaviour.Behaviour


@dataclass
class BuiltTree:
    root: py_trees.behaviour.Behaviour
    nodes: list[TreeNode]
    initial_blackboard: dict[str, Any] = field(default_factory=dict)
    scene: str | None = None
    source: str = ""
    scorer: str | None = None  # the file's `scorer:`: how trrg-trials judges a run
    scorer_loc: Location | None = None

    @classmethod
    def from_root(cls, root: py_trees.behaviour.Behaviour) -> BuiltTree:
        """A tree of behaviours built by hand in Python (tests, benchmarks).

        The root's path is its `path` attribute (trrg_bt nodes) or its name; below it,
        paths are made of names.
        """
        nodes = []

        def visit(node: py_trees.behaviour.Behaviour, depth: int, parent: str) -> None:
            path = f"{parent}/{node.name}" if parent else getattr(node, "path", node.name)
            type_name = getattr(node, "type_name", "") or type(node).__name__
            nodes.append(TreeNode(path, depth, type_name, node))
            for child in node.children:
                visit(child, depth + 1, path)

        visit(root, 0, "")
        return cls(root=root, nodes=nodes)

    def path_of(self, behaviour: py_trees.behaviour.Behaviour) -> str:
        return self._paths()[id(behaviour)]

    def _paths(self) -> dict[int, str]:
        cached = self.__dict__.get("_path_cache")
        if cached is None:
            cached = {id(n.behaviour): n.path for n in self.nodes}
            self.__dict__["_path_cache"] = cached
        return cached

    def node(self, path: str) -> TreeNode:
        for node in self.nodes:
            if node.path == path:
                return node
        raise KeyError(path)
