"""Turn a validated Document into a `BuiltTree`: py_trees behaviours, every node's
readable path, keys and subtrees resolved.

Keys: `{/abs}` is global; `{key}` in the main tree is `/key`; in a subtree instance it
is private to that instance (`/<instance path>/key`) unless a port remaps it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import py_trees

from trrg_bt.errors import Location, TreeError, TreeErrors, did_you_mean
from trrg_bt.tree.blackboard import Ref
from trrg_bt.tree.document import Catalogue, Document, KeyRef, NodeSpec
from trrg_bt.tree.loader import absolute_key
from trrg_bt.tree.node import Action
from trrg_bt.tree.params import ParamValueError, coerce, param_specs
from trrg_bt.tree.yaml_source import collector_paused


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


@dataclass
class Scope:
    prefix: str
    remap: dict[str, str] = field(default_factory=dict)
    absolute: set[str] = field(default_factory=set)  # `{/keys}` written in YAML, shared

    def resolve(self, key: str) -> str:
        if key.startswith("/"):
            self.absolute.add(key)
            return key
        return self.remap.get(key, self.prefix + key)

    def inner(self, prefix: str) -> Scope:
        """The scope of a subtree used inside this one."""
        return Scope(prefix, absolute=self.absolute)


def build(
    document: Document, catalogue: Catalogue, overrides: Mapping[str, Any] | None = None
) -> BuiltTree:
    """Build the document's main tree.

    Args:
        overrides: blackboard values from `--set key=value`, keys as in the main tree.

    Raises:
        TreeErrors: a node could not be constructed, or a bound value is invalid.
    """
    builder = _Builder(document, catalogue)
    builder.initial.update(document.blackboard)
    root_spec = document.trees[document.main].root
    scope = Scope("/")
    with collector_paused():  # as loading: else the cost per node grows with the tree
        root = builder.node(root_spec, scope, root_spec.path, depth=0)
    builder.set_overrides(overrides or {})
    builder.check_bound_values()
    builder.check_unwritten_keys(scope.absolute)
    if builder.errors:
        raise TreeErrors(builder.errors)
    return BuiltTree(
        root=root,
        nodes=builder.nodes,
        initial_blackboard=builder.initial,
        scene=document.scene,
        source=document.path,
        scorer=document.scorer,
        scorer_loc=document.scorer_loc,
    )


class _Builder:
    def __init__(self, document: Document, catalogue: Catalogue):
        self.document = document
        self.catalogue = catalogue
        self.nodes: list[TreeNode] = []
        self.initial: dict[str, Any] = {}
        self.errors: list[TreeError] = []
        self._leaves: list[tuple[Action, NodeSpec]] = []
        self._bound_controls: list[tuple[Any, NodeSpec, dict[str, Ref]]] = []
        self.read_keys: set[str] = set()  # every key a node reads or writes
        self.written_keys: set[str] = set()  # keys some node writes (outputs)

    def node(
        self, spec: NodeSpec, scope: Scope, path: str, depth: int
    ) -> py_trees.behaviour.Behaviour:
        if spec.kind == "subtree":
            return self._subtree(spec, scope, path, depth)
        slot = len(self.nodes)
        self.nodes.append(None)  # type: ignore[arg-type]  # filled below, keeps pre-order
        if spec.kind == "action":
            behaviour = self._leaf(spec, scope, path)
        else:
            children = [
                self.node(child, scope, _rebase(child.path, spec.path, path), depth + 1)
                for child in spec.children
            ]
            control = self.catalogue.controls[spec.type_name]
            values = dict(spec.params)
            for name in control.key_params:
                if name in values:
                    values[name] = scope.resolve(values[name])
                    self.written_keys.add(values[name])
                    self.read_keys.add(values[name])
            refs = {
                name: Ref(scope.resolve(value.key))
                for name, value in values.items()
                if isinstance(value, KeyRef)
            }
            literals = {name: value for name, value in values.items() if name not in refs}
            self.read_keys |= {ref.key for ref in refs.values()}
            behaviour = control.build(spec.name, control.Params(**literals), children)
            if refs:
                behaviour.bind(path, control.Params, literals, refs)
                self._bound_controls.append((behaviour, spec, refs))
        self.nodes[slot] = TreeNode(path, depth, spec.type_name, behaviour)
        return behaviour

    def _leaf(self, spec: NodeSpec, scope: Scope, path: str) -> py_trees.behaviour.Behaviour:
        cls = self.catalogue.leaves[spec.type_name]
        params = {
            k: Ref(scope.resolve(v.key)) if isinstance(v, KeyRef) else v
            for k, v in spec.params.items()
        }
        ports = {
            p.name: scope.resolve(p.default_key or p.name) for p in (*cls.inputs, *cls.outputs)
        }
        ports.update({k: scope.resolve(v.key) for k, v in spec.ports.items()})
        self.read_keys |= {k for k in ports.values() if "{" not in k}
        self.read_keys |= {ref.key for ref in params.values() if isinstance(ref, Ref)}
        self.written_keys |= {ports[p.name] for p in cls.outputs}
        try:
            behaviour = cls(name=spec.name, path=path, params=params, ports=ports)
        except (TypeError, ValueError) as error:
            self.errors.append(TreeError(spec.loc, f"invalid '{spec.type_name}': {error}", path))
            return py_trees.behaviours.Failure(name=spec.name)
        except Exception as error:  # a bug in a plugin's node type: name where it lives
            self.errors.append(
                TreeError(
                    spec.loc,
                    f"node type '{spec.type_name}' ({cls.__module__}.{cls.__qualname__}) could"
                    f" not be made: {type(error).__name__}: {error}",
                    path,
                )
            )
            return py_trees.behaviours.Failure(name=spec.name)
        self._leaves.append((behaviour, spec))
        return behaviour

    def _subtree(
        self, spec: NodeSpec, scope: Scope, path: str, depth: int
    ) -> py_trees.behaviour.Behaviour:
        tree = self.document.trees[spec.subtree_id]
        inner = scope.inner("/" + path + "/")
        for port, value in spec.subtree_ports.items():
            if isinstance(value, KeyRef):
                inner.remap[port] = scope.resolve(value.key)
            else:
                self.initial[inner.resolve(port)] = value
        root = _named(tree.root, spec.name)
        return self.node(root, inner, path, depth)

    def set_overrides(self, overrides: Mapping[str, Any]) -> None:
        """`--set` values; a key the tree never uses is a mistake worth stopping for."""
        known = self.read_keys | set(self.initial)
        for key, value in overrides.items():
            full = absolute_key(key)
            if full not in known:
                names = sorted(k.lstrip("/") for k in known)
                hint = did_you_mean(key.lstrip("/"), names)
                self.errors.append(
                    TreeError(None, f"--set {key}: the tree uses no key '{full}'{hint}")
                )
            self.initial[full] = value

    def check_unwritten_keys(self, absolute: set[str]) -> None:
        """A `{key}` of the tree that nothing sets would fail when its node starts.

        Keys written as `{/absolute}` are left alone: sensors and the runner write those.
        """
        available = set(self.initial) | self.written_keys | absolute
        for behaviour, spec in self._leaves:
            for name, value in spec.params.items():
                if isinstance(value, KeyRef) and not value.is_absolute:
                    key = behaviour.bound_params[name].key
                    if key not in available:
                        self.errors.append(_unset(spec, name, value, key, behaviour.path))
        for behaviour, spec, refs in self._bound_controls:
            for name, ref in refs.items():
                value = spec.params[name]
                if not value.is_absolute and ref.key not in available:
                    self.errors.append(_unset(spec, name, value, ref.key, behaviour.bound_path))

    def check_bound_values(self) -> None:
        """Values known before the run (defaults, --set, port literals) must fit their params."""
        for behaviour, spec in self._leaves:
            specs = {s.name: s for s in behaviour.param_specs()}
            for name, ref in behaviour.bound_params.items():
                if ref.key not in self.initial:
                    continue
                try:
                    coerce(specs[name], self.initial[ref.key])
                except ParamValueError as error:
                    self.errors.append(
                        TreeError(spec.loc, f"value of {ref} does not fit: {error}", behaviour.path)
                    )
        for behaviour, spec, refs in self._bound_controls:
            if not all(ref.key in self.initial for ref in refs.values()):
                continue
            specs = {s.name: s for s in param_specs(behaviour.params_cls)}
            try:
                known = {name: coerce(specs[name], self.initial[r.key]) for name, r in refs.items()}
                behaviour.params_cls(**behaviour.literals, **known)
            except (ParamValueError, TypeError, ValueError) as error:
                shown = ", ".join(str(ref) for ref in refs.values())
                self.errors.append(
                    TreeError(
                        spec.loc, f"value of {shown} does not fit: {error}", behaviour.bound_path
                    )
                )


def _unset(spec: NodeSpec, name: str, value: KeyRef, key: str, path: str) -> TreeError:
    return TreeError(
        spec.loc,
        f"'{name}' reads {{{value.key}}} ({key}), which nothing sets: give it under"
        " 'blackboard:', with --set, or through a subtree port",
        path,
    )


def _rebase(child_path: str, old_parent: str, new_parent: str) -> str:
    """A child's path under its parent's new path (subtree instances move paths)."""
    return new_parent + child_path[len(old_parent) :]


def _named(spec: NodeSpec, name: str) -> NodeSpec:
    """`spec` with a different name: a subtree's root takes the subtree node's name."""
    if spec.name == name:
        return spec
    copy = NodeSpec(**{**spec.__dict__, "name": name})
    return copy
