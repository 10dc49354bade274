"""Load tree files: parse, follow imports, validate every node against its declaration.

All problems are collected before anything is built, each with `file:line:col` and the
node path, so a tree that loads is a tree whose structure and parameters are right.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from trrg_bt.errors import Location, TreeError, TreeErrors, brief, did_you_mean
from trrg_bt.tree.blackboard import looks_like_ref, ref_name
from trrg_bt.tree.control import ControlType
from trrg_bt.tree.document import Catalogue, Document, KeyRef, NodeSpec, TreeDef
from trrg_bt.tree.limits import LIMITS, Limits
from trrg_bt.tree.params import ParamSpec, ParamValueError, coerce
from trrg_bt.tree.subtree_uses import (
    expanded_size,
    shortest_cycle,
    trees_on_cycles,
    used_first,
)
from trrg_bt.tree.units import spelled_unit, strip_unit
from trrg_bt.tree.yaml_source import Located, ValueBudget, collector_paused, parse, read_file

FORMAT_VERSION = 1
TOP_LEVEL_KEYS = (
    "version",
    "main",
    "trees",
    "imports",
    "scene",
    "scorer",
    "blackboard",
    "description",
)
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")  # tree ids and node names


def load(path: str | Path, catalogue: Catalogue, limits: Limits = LIMITS) -> Document:
    """Load and validate the tree file at `path` and everything it imports.

    Raises:
        TreeErrors: every problem found, in file order (at most `limits.errors`).
    """
    if Path(path).suffix.lower() == ".xml":  # BehaviorTree.CPP's form of the same file
        from trrg_bt.tree.btcpp import load_xml

        return load_xml(Path(path), catalogue, limits)
    return _Loader(catalogue, limits).load_root(Path(path))


def load_text(
    text: str, catalogue: Catalogue, file: str = "<string>", limits: Limits = LIMITS
) -> Document:
    """Like `load`, for YAML given as text; imports resolve from the current directory."""
    return _Loader(catalogue, limits).load_root(Path(file), text=text)


class _Stop(Exception):
    """The load stops at a limit: too many problems, or too many nodes (already said)."""


class _Loader:
    def __init__(self, catalogue: Catalogue, limits: Limits = LIMITS):
        self.catalogue = catalogue
        self.limits = limits
        self.budget = ValueBudget(limits.values)  # shared by the root file and its imports
        self.errors: list[TreeError] = []
        self.trees: dict[str, TreeDef] = {}
        self.declared: dict[str, Location] = {}  # every tree id, valid or not
        self.loaded_files: set[Path] = set()
        self._declarations: dict[int, tuple[dict[str, ParamSpec], set[str]]] = {}
        self.nodes_read = 0  # in every tree of every file, against limits.tree_nodes

    def error(self, loc: Location | None, message: str, path: str | None = None) -> None:
        self.errors.append(TreeError(loc, message, path))
        self._check_error_count()

    def _check_error_count(self) -> None:
        if len(self.errors) >= self.limits.errors:
            note = f"stopped after {len(self.errors)} problems: fix these and load again"
            self.errors.append(TreeError(None, note))
            raise _Stop

    # --- files and imports -----------------------------------------------------------
    def load_root(self, path: Path, text: str | None = None) -> Document:
        try:
            with collector_paused():
                return self._load_root(path, text)
        except _Stop:
            raise TreeErrors(self.errors) from None

    def _load_root(self, path: Path, text: str | None) -> Document:
        doc = self._load_file(path, chain=[], text=text)
        settings: dict[str, Any] = {}
        main_id: str | None = None
        if doc is not None:
            main_loc = doc.key_locs.get("main", doc.loc)
            main = doc.value.get("main")
            if main is None:
                self.error(doc.loc, "no 'main': name the tree to run, e.g. 'main: pick'")
            elif not isinstance(main.value, str):
                self.error(main_loc, "'main' must be a tree id")
            elif main.value not in self.declared:
                hint = did_you_mean(main.value, self.declared)
                self.error(main.loc, f"main tree '{main.value}' is not defined{hint}")
            else:
                main_id = main.value
            settings = self._run_settings(doc.value)  # before the check: they add errors
        self._check_subtrees(main_id)
        if self.errors:
            raise TreeErrors(self.errors)
        assert doc is not None
        return Document(path=str(path), main=doc.value["main"].value, trees=self.trees, **settings)

    def _run_settings(self, values: dict[str, Located]) -> dict[str, Any]:
        """The root file's optional keys that set up a run rather than define trees."""
        scorer = values.get("scorer")
        return {
            "scene": self._optional_str(values, "scene"),
            "blackboard": self._blackboard_defaults(values.get("blackboard")),
            "description": self._optional_str(values, "description") or "",
            "scorer": self._optional_str(values, "scorer"),
            "scorer_loc": scorer.loc if scorer is not None else None,
        }

    def _load_file(self, path: Path, chain: list[Path], text: str | None = None):
        resolved = _real_path(path)
        if text is None:
            text, errors = read_file(path, "tree file", self.limits)
            if text is None:
                self.errors += errors
                self._check_error_count()
                return None
        self.loaded_files.add(resolved or path)
        doc, errors = parse(text, str(path), self.limits, self.budget)
        self.errors += errors
        if len(errors) > self.limits.errors:
            raise _Stop  # the reader stopped at the limit, and said so
        self._check_error_count()
        if doc is None:
            return None
        if not doc.is_map:
            self.error(doc.loc, "a tree file is a mapping with 'version', 'main' and 'trees'")
            return None
        values = doc.value
        for key in values:
            if key not in TOP_LEVEL_KEYS:
                hint = did_you_mean(key, TOP_LEVEL_KEYS)
                self.error(doc.key_locs[key], f"unknown top-level key '{key}'{hint}")
        version = values.get("version")
        if version is None:
            self.error(doc.loc, f"missing 'version: {FORMAT_VERSION}'")
        elif version.value != FORMAT_VERSION:
            self.error(
                version.loc,
                f"unsupported format version {brief(version.value)};"
                f" this is version {FORMAT_VERSION}",
            )
        self._load_imports(path, values.get("imports"), [*chain, resolved or path])
        trees = values.get("trees")
        if trees is None:
            self.error(doc.loc, "missing 'trees': a mapping of tree id to root node")
        elif not trees.is_map:
            self.error(trees.loc, "'trees' must map tree ids to root nodes")
        else:
            for tree_id, body in trees.value.items():
                self._add_tree(tree_id, body, trees.key_locs[tree_id])
        return doc

    def _load_imports(self, path: Path, imports: Located | None, chain: list[Path]) -> None:
        if imports is None:
            return
        if not imports.is_list:
            self.error(imports.loc, "'imports' must be a list of file paths")
            return
        for item in imports.value:
            if not isinstance(item.value, str):
                self.error(item.loc, "an import is a path to a tree file")
                continue
            target = _real_path(path.parent / item.value)
            if target is None:
                self.error(
                    item.loc, f"imported file '{item.value}' cannot be found (a symlink loop?)"
                )
                continue
            if target in chain:
                cycle = " -> ".join(p.name for p in [*chain[chain.index(target) :], target])
                self.error(item.loc, f"import cycle: {cycle}")
                continue
            if target in self.loaded_files:
                continue
            if target.is_dir():
                self.error(item.loc, f"imported file '{item.value}' is a directory ({target})")
                continue
            if target.exists() and not target.is_file():
                self.error(item.loc, f"imported file '{item.value}' is not a regular file")
                continue
            if not target.is_file():
                self.error(item.loc, f"imported file '{item.value}' not found (looked at {target})")
                continue
            if len(chain) >= self.limits.import_depth:
                self.error(
                    item.loc,
                    f"imports nested more than {self.limits.import_depth} files deep",
                )
                continue
            self._load_file(target, chain)

    # --- trees and nodes -------------------------------------------------------------
    def _add_tree(self, tree_id: str, body: Located, loc: Location) -> None:
        if not NAME.match(str(tree_id)):
            self.error(loc, f"tree id '{tree_id}' must be a plain name (letters, digits, _ or -)")
            return
        if tree_id in self.declared:
            first = self.declared[tree_id]
            self.error(loc, f"tree id '{tree_id}' is defined twice (first at {first})")
            return
        self.declared[tree_id] = loc
        root = self._node(body, parent_path="", name=tree_id)
        if root is not None:
            self.trees[tree_id] = TreeDef(tree_id, root, loc)

    def _node(self, item: Located, parent_path: str, name: str | None = None) -> NodeSpec | None:
        """Validate one node: a one-key mapping `{type: body}` or a bare type name."""
        self.nodes_read += 1
        if self.nodes_read > self.limits.tree_nodes:
            message = (
                f"the trees hold more than {self.limits.tree_nodes:,} nodes, the limit that"
                " keeps loading bounded"
            )
            self.errors.append(TreeError(item.loc, message, parent_path or None))
            raise _Stop
        if isinstance(item.value, str):
            type_name, body, type_loc = item.value, Located(None, item.loc), item.loc
        elif item.is_map and len(item.value) == 1:
            type_name = next(iter(item.value))
            body, type_loc = item.value[type_name], item.key_locs[type_name]
        elif item.is_map and item.value:
            keys = list(item.value)
            hint = ""
            if keys[0] in self.catalogue.names() and item.value[keys[0]].value is None:
                hint = f"; indent the parameters under '{keys[0]}:'"
            self.error(
                item.loc,
                f"a node is a mapping with one key, its type; found {', '.join(keys)}{hint}",
                parent_path or None,
            )
            return None
        else:
            self.error(item.loc, "expected a node such as 'roll: {finger: A}'", parent_path or None)
            return None
        provisional = f"{parent_path}/{name or type_name}" if parent_path else (name or type_name)
        if body.value is None:
            body = Located({}, body.loc)
        if not body.is_map:
            self.error(
                body.loc,
                f"the body of '{type_name}' must be a mapping of parameters,"
                f" got {brief(body.plain())}",
                provisional,
            )
            return None
        custom = body.value.get("name")
        if custom is not None:
            if not isinstance(custom.value, str) or not NAME.match(custom.value):
                self.error(
                    custom.loc,
                    "a node name is a plain name (letters, digits, _ or -):"
                    f" {brief(custom.plain())}",
                    parent_path or None,
                )
            elif name is None:
                name = custom.value
        node_name = name or type_name
        path = f"{parent_path}/{node_name}" if parent_path else node_name
        if type_name == "subtree":
            return self._subtree(body, type_loc, path, node_name)
        if type_name in self.catalogue.controls:
            return self._control(
                self.catalogue.controls[type_name], body, type_loc, path, node_name
            )
        if type_name in self.catalogue.leaves:
            return self._leaf(self.catalogue.leaves[type_name], body, type_loc, path, node_name)
        hint = did_you_mean(type_name, self.catalogue.names())
        self.error(type_loc, f"unknown node type '{type_name}'{hint}", path)
        return None

    def _leaf(self, cls: type, body: Located, loc: Location, path: str, name: str) -> NodeSpec:
        specs, ports = self._declaration(cls)
        node = NodeSpec(cls.type_name, "action", name, path, loc)
        for key, value in body.value.items():
            key_loc = body.key_locs[key]
            if key == "name":
                continue
            if key in specs:
                parsed = self._param(specs[key], value, path)
                if parsed is not _INVALID:
                    node.params[key] = parsed
            elif key in ports:
                ref = self._ref(value, path, f"port '{key}'")
                if ref is not None:
                    node.ports[key] = ref
            else:
                self._unknown_key(key, key_loc, path, cls.type_name, specs, {*ports, "name"})
        self._missing(specs, body.value, loc, path, cls.type_name)
        self._check_together(cls.Params, node.params, loc, path, cls.type_name)
        return node

    def _control(
        self, control: ControlType, body: Located, loc: Location, path: str, name: str
    ) -> NodeSpec:
        specs, _ = self._declaration(control)
        node = NodeSpec(control.type_name, control.kind, name, path, loc)
        structural = "children" if control.kind == "composite" else "child"
        for key, value in body.value.items():
            if key in ("name", structural):
                continue
            if key in specs:
                parsed = self._param(specs[key], value, path)
                if isinstance(parsed, KeyRef) and key in control.key_params:
                    node.params[key] = parsed.key  # a key either way: `{k}` or `k`
                elif isinstance(parsed, KeyRef) and key in control.bound_params:
                    node.params[key] = parsed  # read when the node starts
                elif isinstance(parsed, KeyRef):
                    self.error(value.loc, f"'{key}' of a {control.kind} must be a literal", path)
                elif parsed is not _INVALID:
                    node.params[key] = parsed
            else:
                wrong = {"children": "child", "child": "children"}.get(key)
                if wrong == structural:
                    noun = "one 'child'" if structural == "child" else "a 'children' list"
                    self.error(
                        body.key_locs[key],
                        f"'{control.type_name}' takes {noun}, not '{key}'",
                        path,
                    )
                else:
                    self._unknown_key(
                        key,
                        body.key_locs[key],
                        path,
                        control.type_name,
                        specs,
                        {"name", structural},
                    )
        self._missing(specs, body.value, loc, path, control.type_name)
        self._check_together(control.Params, node.params, loc, path, control.type_name)
        node.children = self._children(body, structural, loc, path, control)
        if control.type_name == "parallel":
            names = {child.name for child in node.children}
            chosen = Counter(node.params.get("selected", ()))
            for twice in sorted(n for n, count in chosen.items() if count > 1):
                self.error(
                    body.key_locs.get("selected", loc), f"'selected' names '{twice}' twice", path
                )
            for selected in node.params.get("selected", ()):
                if selected not in names:
                    hint = did_you_mean(str(selected), names)
                    self.error(
                        body.key_locs.get("selected", loc),
                        f"'selected' names '{selected}', which is not a child{hint}",
                        path,
                    )
            if node.params.get("policy") == "success_on_selected" and not node.params.get(
                "selected"
            ):
                self.error(loc, "policy success_on_selected needs a 'selected' list", path)
        return node

    def _children(
        self, body: Located, structural: str, loc: Location, path: str, control: ControlType
    ) -> list[NodeSpec]:
        raw = body.value.get(structural)
        if raw is None:
            other = "children" if structural == "child" else "child"
            if other not in body.value:  # else already reported as the wrong key
                self.error(loc, f"'{control.type_name}' needs '{structural}'", path)
            return []
        items = [raw] if structural == "child" else raw.value
        if structural == "children" and (not raw.is_list or not raw.value):
            self.error(
                raw.loc, f"'children' of '{control.type_name}' must be a non-empty list", path
            )
            return []
        if structural == "child" and raw.is_list:
            self.error(
                raw.loc, f"'{control.type_name}' decorates one 'child' node, not a list", path
            )
            return []
        children: list[NodeSpec] = []
        for item, name in zip(items, self._sibling_names(items, path), strict=True):
            child = self._node(item, parent_path=path, name=name)
            if child is not None:
                children.append(child)
        return children

    def _declaration(self, node_type: Any) -> tuple[dict[str, ParamSpec], set[str]]:
        """A node type's parameters by name and its port names, worked out once per type."""
        known = self._declarations.get(id(node_type))  # the catalogue keeps each type alive
        if known is None:
            specs = {s.name: s for s in node_type.param_specs()}
            declared = (*getattr(node_type, "inputs", ()), *getattr(node_type, "outputs", ()))
            known = self._declarations[id(node_type)] = (specs, {p.name for p in declared})
        return known

    def _sibling_names(self, items: list[Located], path: str) -> list[str | None]:
        """Unique names for siblings: explicit `name:`s as given (twice is an error), the
        rest their type or subtree id, numbered `_2`, `_3`... past names already taken."""
        wanted = [self._intended_name(item) for item in items]
        explicit: dict[str, Location] = {}
        for item, (name, given) in zip(items, wanted, strict=True):
            if given and name is not None:
                if name in explicit:
                    self.error(
                        item.loc,
                        f"two children are named '{name}' (the first at line"
                        f" {explicit[name].line}); names of siblings must differ",
                        path,
                    )
                explicit.setdefault(name, item.loc)
        taken = set(explicit)
        last_number: dict[str, int] = {}  # per default name: the numbers below are all taken
        names: list[str | None] = []
        for name, given in wanted:
            if name is None or given:
                names.append(name)
                continue
            count = last_number.get(name, 1)
            unique = name if count == 1 else f"{name}_{count}"
            while unique in taken:
                count += 1
                unique = f"{name}_{count}"
            last_number[name] = count
            taken.add(unique)
            names.append(unique)
        return names

    @staticmethod
    def _intended_name(item: Located) -> tuple[str | None, bool]:
        """The name a child asks for (`name:`, a subtree's id, or its type), and whether
        it was given explicitly with `name:`."""
        if isinstance(item.value, str):
            return item.value, False
        if not (item.is_map and len(item.value) == 1):
            return None, False
        type_name, body = next(iter(item.value.items()))
        if body.is_map:
            custom = body.value.get("name")
            if custom is not None and isinstance(custom.value, str):
                return custom.value, True
            tree_id = body.value.get("id")
            if type_name == "subtree" and tree_id is not None and isinstance(tree_id.value, str):
                return tree_id.value, False
        return type_name, False

    def _subtree(self, body: Located, loc: Location, path: str, name: str) -> NodeSpec | None:
        node = NodeSpec("subtree", "subtree", name, path, loc)
        tree_id = body.value.get("id")
        if tree_id is None or not isinstance(tree_id.value, str):
            self.error(loc, "'subtree' needs 'id: <tree id>'", path)
            return None
        node.subtree_id = tree_id.value
        for key in body.value:
            if key not in ("id", "ports", "name"):
                hint = did_you_mean(key, ("id", "ports", "name"))
                self.error(body.key_locs[key], f"unknown key '{key}' for subtree{hint}", node.path)
        ports = body.value.get("ports")
        if ports is not None:
            if not ports.is_map:
                self.error(ports.loc, "'ports' maps the subtree's keys to '{key}' or values", path)
            else:
                for port, value in ports.value.items():
                    node.subtree_ports[port] = (
                        self._ref(value, node.path, f"port '{port}'")
                        if looks_like_ref(value.value)
                        else value.plain()
                    )
        node.loc = tree_id.loc
        return node

    # --- values ----------------------------------------------------------------------
    def _param(self, spec: ParamSpec, value: Located, path: str) -> Any:
        if not value.readable:
            return _INVALID  # reported where it was read
        if looks_like_ref(value.value):
            ref = self._ref(value, path, f"'{spec.name}'")
            return ref if ref is not None else _INVALID
        try:
            return coerce(spec, value.plain())
        except ParamValueError as error:
            self.error(value.loc, str(error), path)
            return _INVALID

    def _ref(self, value: Located, path: str, what: str) -> KeyRef | None:
        key = ref_name(value.value)
        if key is None and not value.readable:
            return None  # reported where it was read
        if key is None:
            self.error(
                value.loc,
                f"{what} must be a blackboard key in braces like '{{key}}' or '{{/abs/key}}',"
                f" got {brief(value.plain())}",
                path,
            )
            return None
        return KeyRef(key)

    def _unknown_key(
        self,
        key: str,
        loc: Location,
        path: str,
        type_name: str,
        specs: dict[str, ParamSpec],
        others: set[str],
    ) -> None:
        same_stem = [s for s in specs.values() if strip_unit(s.name) == strip_unit(key) and s.unit]
        if same_stem and spelled_unit(key) != same_stem[0].unit:
            spec = same_stem[0]
            self.error(
                loc,
                f"'{type_name}' has no '{key}': it takes {strip_unit(key)} in {spec.unit}"
                f" as '{spec.name}' (a value like \"90 deg/s\" is converted)",
                path,
            )
            return
        hint = did_you_mean(key, [*specs, *others])
        known = ", ".join(sorted(specs)) or "none"
        self.error(
            loc, f"unknown parameter '{key}' for '{type_name}'{hint}; parameters: {known}", path
        )

    def _missing(
        self,
        specs: dict[str, ParamSpec],
        given: dict[str, Any],
        loc: Location,
        path: str,
        type_name: str,
    ) -> None:
        for spec in specs.values():
            if spec.required and spec.name not in given:
                unit = f" ({spec.unit})" if spec.unit else ""
                self.error(loc, f"'{type_name}' needs '{spec.name}'{unit}: {spec.doc}", path)

    def _check_together(
        self, params_cls: type, params: dict[str, Any], loc: Location, path: str, type_name: str
    ) -> None:
        """Rules across parameters (the declaration's __post_init__), once all are literal."""
        if any(isinstance(v, KeyRef) for v in params.values()):
            return  # checked when the node starts, with the blackboard's values
        try:
            params_cls(**params)
        except TypeError:
            pass  # a missing or unknown parameter, already reported
        except ValueError as error:
            self.error(loc, f"'{type_name}': {error}", path)
        except ArithmeticError as error:  # a check's arithmetic on extreme values
            self.error(loc, f"'{type_name}': the parameters cannot be checked: {error}", path)

    def _optional_str(self, values: dict[str, Located], key: str) -> str | None:
        item = values.get(key)
        if item is None:
            return None
        if not isinstance(item.value, str):
            self.error(item.loc, f"'{key}' must be a string")
            return None
        return item.value

    def _blackboard_defaults(self, item: Located | None) -> dict[str, Any]:
        if item is None:
            return {}
        if not item.is_map:
            self.error(item.loc, "'blackboard' maps keys to initial values")
            return {}
        return {absolute_key(k): v.plain() for k, v in item.value.items()}

    # --- whole-document checks -------------------------------------------------------
    def _check_subtrees(self, main: str | None) -> None:
        """Subtree ids and ports; cycles; and the main tree's size with its subtrees
        expanded, which can grow as the power of the nesting (a tree using another twice,
        which uses another twice...): checked before anything is built."""
        uses: dict[str, list[str]] = {}  # tree id -> the tree ids it uses, once each
        free_by_tree: dict[str, set[str]] = {}
        for tree_id, tree in self.trees.items():
            used: dict[str, None] = {}
            for node in _walk(tree.root):
                if node.kind != "subtree" or node.subtree_id is None:
                    continue
                if node.subtree_id not in self.trees:
                    if node.subtree_id not in self.declared:  # else its own errors say why
                        hint = did_you_mean(node.subtree_id, self.declared)
                        self.error(
                            node.loc,
                            f"subtree id '{node.subtree_id}' is not defined{hint}",
                            node.path,
                        )
                    continue
                used[node.subtree_id] = None
                free = free_by_tree.get(node.subtree_id)
                if free is None:
                    free = free_by_tree[node.subtree_id] = free_keys(
                        self.trees, node.subtree_id, self.catalogue
                    )
                for port in node.subtree_ports:
                    if port not in free:
                        hint = did_you_mean(port, free)
                        used_keys = ", ".join(sorted(free)) or "none"
                        self.error(
                            node.loc,
                            f"subtree '{node.subtree_id}' uses no key '{port}'{hint};"
                            f" its keys: {used_keys}",
                            node.path,
                        )
            uses[tree_id] = list(used)
        on_cycles = trees_on_cycles(uses)
        for tree_id in self.trees:
            if tree_id in on_cycles:
                cycle = shortest_cycle(uses, tree_id, on_cycles[tree_id])
                if len(cycle) > 12:  # the ends say where it starts and closes
                    cycle = [*cycle[:6], f"({len(cycle) - 10:,} more)", *cycle[-4:]]
                self.error(self.trees[tree_id].loc, "subtree cycle: " + " -> ".join(cycle), tree_id)
        if main in self.trees and not on_cycles:
            self._check_expanded_size(main, uses)

    def _check_expanded_size(self, main: str, uses: dict[str, list[str]]) -> None:
        nodes_cap = self.limits.tree_nodes + 1  # past the limit the exact count is moot
        measured: dict[str, tuple[int, int]] = {}
        for tree_id in used_first(uses, main):
            measured[tree_id] = expanded_size(self.trees[tree_id].root, measured, nodes_cap)
        nodes, depth = measured[main]
        loc = self.trees[main].loc
        if nodes > self.limits.tree_nodes:
            self.error(
                loc,
                f"tree '{main}' has more than {self.limits.tree_nodes:,} nodes with its"
                " subtrees expanded, the limit that keeps building and running it bounded",
                main,
            )
        if depth > self.limits.tree_depth:
            self.error(
                loc,
                f"tree '{main}' nests {depth} levels deep with its subtrees expanded (a"
                f" subtree use counts as a level); the limit is {self.limits.tree_depth}",
                main,
            )


_INVALID = object()


def absolute_key(key: str) -> str:
    """A key as written in the main tree's scope (`deck_pose` -> `/deck_pose`)."""
    return key if key.startswith("/") else "/" + key


def _walk(root: NodeSpec) -> Iterator[NodeSpec]:
    """Every node of a tree, in pre-order."""
    pending = [root]
    while pending:
        node = pending.pop()
        yield node
        pending.extend(reversed(node.children))


def _real_path(path: Path) -> Path | None:
    """`path` with every symlink resolved, or None when it cannot be (a symlink loop)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError, ValueError):  # RuntimeError: Python < 3.13's loop error
        return None


def free_keys(trees: dict[str, TreeDef], tree_id: str, catalogue: Catalogue) -> set[str]:
    """Relative blackboard keys a tree reads or writes: what its ports can remap.

    They are the `{key}`s written in it, the keys its control nodes write, and the
    relative default keys of its nodes' declared ports.
    """
    keys: set[str] = set()
    for node in _walk(trees[tree_id].root):
        values = [*node.params.values(), *node.ports.values(), *node.subtree_ports.values()]
        keys |= {v.key for v in values if isinstance(v, KeyRef) and not v.is_absolute}
        control = catalogue.controls.get(node.type_name)
        if control is not None:
            keys |= {node.params[p] for p in control.key_params if p in node.params}
        leaf = catalogue.leaves.get(node.type_name) if node.kind == "action" else None
        if leaf is not None:
            for port in (*leaf.inputs, *leaf.outputs):
                default = port.default_key or port.name
                if port.name not in node.ports and not default.startswith("/"):
                    keys.add(default)
    return {k for k in keys if not k.startswith("/")}
