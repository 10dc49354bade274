"""BehaviorTree.CPP v4 XML: a tree file as BT.CPP and Groot2 read it, and back.

Export keeps every tree of a file (subtrees stay `<BehaviorTree ID=...>` used by `<SubTree>`
with their port remapping) and adds a `TreeNodesModel` entry for every node type used that
is not one of BT.CPP's own, with each parameter and port, its type, default and doc, all
from the node type's one declaration. Control types that are exactly a BT.CPP node become
that node (`sequence` is `Sequence`, `timeout` is `Timeout` in ms, ...); the others are
written as node types of their own, in the model like any leaf. Blackboard references stay
`{key}`. The run settings BT.CPP has no place for (scene, scorer, description, initial
blackboard) go in a `<TrrgBT>` element, which BT.CPP and Groot2 ignore.

Import reads such XML (ours, or BT.CPP XML written by hand with our node types) into the
YAML form and loads that with the YAML loader, so the same checks apply and every problem
is reported at the XML element's line and column.
"""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.parsers import expat

from trrg_bt.errors import Location, TreeError, TreeErrors
from trrg_bt.tree.control import ControlType
from trrg_bt.tree.limits import LIMITS, Limits
from trrg_bt.tree.params import REQUIRED, ParamSpec
from trrg_bt.tree.yaml_source import parse_value, read_file

BTCPP_FORMAT = "4"
SETTINGS_TAG = "TrrgBT"  # the run settings BT.CPP has no place for
LIST_SEPARATOR = ";"  # BT.CPP's separator for vectors in a port's text


# --- control types that are BehaviorTree.CPP's own nodes -----------------------------------
@dataclass(frozen=True)
class BuiltIn:
    """One of our control types written as a BT.CPP node: `attributes` gives its ports
    from our parameters (None when these parameters have no BT.CPP form), `params` reads
    them back."""

    ours: str
    theirs: str
    attributes: Callable[[dict[str, Any]], dict[str, str] | None] = lambda params: {}
    params: Callable[[dict[str, str]], dict[str, Any]] = lambda attributes: {}


def _whole_ms(params: dict[str, Any], ours: str, theirs: str) -> dict[str, str] | None:
    milliseconds = params[ours] * 1000.0
    if not math.isfinite(milliseconds) or milliseconds != round(milliseconds):
        return None
    return {theirs: str(round(milliseconds))}


def _parallel_attributes(params: dict[str, Any]) -> dict[str, str] | None:
    policy = params.get("policy", "success_on_all")
    if policy == "success_on_all" and params.get("synchronise", True):
        return {"success_count": "-1", "failure_count": "1"}
    if policy == "success_on_one":
        return {"success_count": "1", "failure_count": "1"}
    return None  # success_on_selected, or not synchronised: our own node type


def _parallel_params(attributes: dict[str, str]) -> dict[str, Any]:
    counts = (attributes.pop("success_count", "-1"), attributes.pop("failure_count", "1"))
    if counts == ("-1", "1"):
        return {}
    if counts == ("1", "1"):
        return {"policy": "success_on_one"}
    # no policy of ours: the loader refuses it and lists the ones there are
    return {"policy": f"success_count={counts[0]}, failure_count={counts[1]}"}


def _seconds(text: str) -> Any:
    """Milliseconds as seconds; text that is no number stays text, for the loader."""
    value = _number(text)
    return value / 1000.0 if isinstance(value, (int, float)) else text


BUILT_INS = (
    BuiltIn("sequence", "Sequence"),
    BuiltIn("reactive_sequence", "ReactiveSequence"),
    BuiltIn("fallback", "Fallback"),
    BuiltIn("selector", "Fallback"),
    BuiltIn("reactive_fallback", "ReactiveFallback"),
    BuiltIn("reactive_selector", "ReactiveFallback"),
    BuiltIn("parallel", "Parallel", _parallel_attributes, _parallel_params),
    BuiltIn("inverter", "Inverter"),
    BuiltIn("force_success", "ForceSuccess"),
    BuiltIn("failure_is_success", "ForceSuccess"),
    BuiltIn("force_failure", "ForceFailure"),
    BuiltIn("success_is_failure", "ForceFailure"),
    BuiltIn(
        "timeout",
        "Timeout",
        lambda p: _whole_ms(p, "duration_s", "msec"),
        lambda a: {"duration_s": _seconds(a.pop("msec", ""))},
    ),
    BuiltIn(
        "delay",
        "Delay",
        lambda p: _whole_ms(p, "duration_s", "delay_msec"),
        lambda a: {"duration_s": _seconds(a.pop("delay_msec", ""))},
    ),
    BuiltIn(
        "retry",
        "RetryUntilSuccessful",
        lambda p: {"num_attempts": _count_text(p["num_failures"])},
        lambda a: {"num_failures": _number(a.pop("num_attempts", ""))},
    ),
    BuiltIn(
        "repeat",
        "Repeat",
        lambda p: {"num_cycles": _count_text(p.get("num_success", -1))},
        lambda a: {"num_success": _number(a.pop("num_cycles", ""))},
    ),
)
_BY_OURS = {b.ours: b for b in BUILT_INS}
_BY_THEIRS = {b.theirs: b for b in reversed(BUILT_INS)}  # the first name is the one read back


def _count_text(value: Any) -> str:
    """A count as BT.CPP writes it: the number, or `{key}` for one read from the blackboard."""
    return f"{{{value.key}}}" if hasattr(value, "key") else str(value)  # a KeyRef: its key


def _number(text: str) -> Any:
    """`text` as a number where it is one; else the text, for the loader to refuse."""
    try:
        value = float(text)
    except ValueError:
        return text
    return int(value) if value.is_integer() and "." not in text and "e" not in text else value


# --- export -----------------------------------------------------------------------------
def to_xml(document, catalogue) -> str:
    """BT.CPP v4 XML of a loaded `Document`: every tree, the main one first, and the model
    of every node type used."""
    root = ET.Element("root", {"BTCPP_format": BTCPP_FORMAT, "main_tree_to_execute": document.main})
    used: dict[str, Any] = {}
    order = [document.main, *(t for t in document.trees if t != document.main)]
    for tree_id in order:
        definition = document.trees[tree_id]
        tree = ET.SubElement(root, "BehaviorTree", {"ID": tree_id})
        if tree_id == document.main and document.description:
            tree.set("_description", document.description)
        tree.append(_element(definition.root, catalogue, used))
    settings = _settings_element(document)
    if settings is not None:
        root.append(settings)
    model = ET.SubElement(root, "TreeNodesModel")
    for type_name in sorted(used):
        model.append(model_entry(type_name, used[type_name]))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _element(node, catalogue, used: dict[str, Any]) -> ET.Element:
    if node.kind == "subtree":
        attributes = {"ID": node.subtree_id, "name": node.name}
        for port, value in node.subtree_ports.items():
            attributes[port] = _value_text(value)
        return ET.Element("SubTree", attributes)
    if node.kind == "action":
        declared = catalogue.leaves[node.type_name]
        specs = {s.name: s for s in declared.param_specs()}
        attributes = {"name": node.name}
        for key, value in node.params.items():
            attributes[key] = _param_text(specs[key], value)
        for key, ref in node.ports.items():
            attributes[key] = f"{{{ref.key}}}"
        used[node.type_name] = declared
        return ET.Element(node.type_name, attributes)
    control = catalogue.controls[node.type_name]
    built_in = _BY_OURS.get(node.type_name)
    theirs = built_in.attributes(node.params) if built_in is not None else None
    if built_in is not None and theirs is not None:
        element = ET.Element(built_in.theirs, {"name": node.name, **theirs})
    else:
        specs = {s.name: s for s in control.param_specs()}
        attributes = {"name": node.name}
        for key, value in node.params.items():
            text = _param_text(specs[key], value)
            attributes[key] = f"{{{value}}}" if key in control.key_params else text
        element = ET.Element(node.type_name, attributes)
        used[node.type_name] = control
    for child in node.children:
        element.append(_element(child, catalogue, used))
    return element


def _settings_element(document) -> ET.Element | None:
    settings = {
        key: value
        for key, value in (
            ("scene", document.scene),
            ("scorer", document.scorer),
            ("description", document.description),
        )
        if value
    }
    if not settings and not document.blackboard:
        return None
    element = ET.Element(SETTINGS_TAG, settings)
    for key, value in document.blackboard.items():
        ET.SubElement(element, "Entry", {"key": key, "value": _value_text(value)})
    return element


def model_entry(type_name: str, declared: Any) -> ET.Element:
    """A `TreeNodesModel` entry: parameters and input ports as input ports, outputs as
    output ports; types as BT.CPP names them, units in the doc."""
    if isinstance(declared, ControlType):
        tag = "Control" if declared.kind == "composite" else "Decorator"
        doc = declared.doc
    else:
        tag = "Condition" if declared.is_condition else "Action"
        doc = declared.summary()
    entry = ET.Element(tag, {"ID": type_name})
    for spec in declared.param_specs():
        attributes = {"name": spec.name, "type": _port_type(spec)}
        if spec.default is not REQUIRED and spec.default is not None:
            attributes["default"] = _param_text(spec, spec.default)
        port = ET.SubElement(entry, "input_port", attributes)
        port.text = spec.doc + (f" [{spec.unit}]" if spec.unit else "")
    for direction, ports in (
        ("input_port", getattr(declared, "inputs", ())),
        ("output_port", getattr(declared, "outputs", ())),
    ):
        for port in ports:
            attributes = {"name": port.name}
            if port.default_key:
                attributes["default"] = f"{{{port.default_key}}}"
            ET.SubElement(entry, direction, attributes).text = port.doc
    element_doc = ET.SubElement(entry, "MetadataFields")
    ET.SubElement(element_doc, "Metadata", {"description": doc})
    return entry


_PORT_TYPES = {
    "float": "double",
    "int": "int",
    "bool": "bool",
    "str": "std::string",
    "vector": "std::vector<double>",
    "list": "std::vector<double>",
}


def _port_type(spec: ParamSpec) -> str:
    return _PORT_TYPES.get(spec.kind, "std::string")


def _param_text(spec: ParamSpec, value: Any) -> str:
    if hasattr(value, "key"):  # a KeyRef
        return f"{{{value.key}}}"
    if isinstance(value, (list, tuple)):
        items = [_scalar_text(item) for item in value]
        if any(LIST_SEPARATOR in item for item in items):
            raise ValueError(
                f"'{spec.name}': an item holds '{LIST_SEPARATOR}', which BT.CPP reads as the"
                " separator of a list"
            )
        return LIST_SEPARATOR.join(items)
    return _scalar_text(value)


def _scalar_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _value_text(value: Any) -> str:
    """A value without a declared type (a subtree port, a blackboard entry) as YAML flow
    text, which import reads back as the same value."""
    if hasattr(value, "key"):
        return f"{{{value.key}}}"
    return _yaml_flow(value)


def _yaml_flow(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_flow(v) for v in value) + "]"
    if isinstance(value, dict):
        return (
            "{"
            + ", ".join(f"{json.dumps(str(k))}: {_yaml_flow(v)}" for k, v in value.items())
            + "}"
        )
    return json.dumps(str(value))


# --- import -----------------------------------------------------------------------------
@dataclass
class _XmlNode:
    tag: str
    attributes: dict[str, str]
    loc: Location
    children: list[_XmlNode] = dataclasses.field(default_factory=list)


class _Refused(Exception):
    def __init__(self, loc: Location | None, message: str):
        super().__init__(message)
        self.error = TreeError(loc, message)


def read_xml(text: str, file: str, limits: Limits = LIMITS) -> _XmlNode:
    """The element tree with each element's position; no DTD, no entities.

    Raises:
        TreeErrors: not well-formed XML, a DOCTYPE, or nesting past `limits.depth`.
    """
    parser = expat.ParserCreate()
    stack: list[_XmlNode] = []
    top: list[_XmlNode] = []

    def here() -> Location:
        return Location(file, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)

    def start(tag: str, attributes: dict[str, str]) -> None:
        if len(stack) >= limits.depth:
            raise _Refused(here(), f"elements nested more than {limits.depth} deep")
        node = _XmlNode(tag, dict(attributes), here())
        (stack[-1].children if stack else top).append(node)
        stack.append(node)

    def end(tag: str) -> None:
        stack.pop()

    def doctype(*_args) -> None:
        raise _Refused(here(), "a DOCTYPE is not read: a tree file has no DTD or entities")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = doctype
    try:
        parser.Parse(text, True)
    except _Refused as refused:
        raise TreeErrors([refused.error]) from None
    except expat.ExpatError as error:
        loc = Location(file, error.lineno, error.offset + 1)
        raise TreeErrors(
            [TreeError(loc, f"not well-formed XML: {expat.errors.messages[error.code]}")]
        ) from None
    if not top or top[0].tag != "root":
        loc = top[0].loc if top else Location(file, 1, 1)
        raise TreeErrors([TreeError(loc, "a BehaviorTree.CPP file has a <root> element")])
    return top[0]


class _YamlWriter:
    """YAML text one node per line, remembering the XML position of every line."""

    def __init__(self, file: str):
        self.lines: list[str] = []
        self.origins: list[Location] = []
        self.start = Location(file, 1, 1)

    def line(self, text: str, origin: Location) -> None:
        self.lines.append(text)
        self.origins.append(origin)

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"

    def origin(self, loc: Location | None) -> Location | None:
        if loc is None or not 1 <= loc.line <= len(self.origins):
            return loc
        return self.origins[loc.line - 1]


def xml_to_yaml(root: _XmlNode, catalogue, file: str, limits: Limits = LIMITS) -> _YamlWriter:
    """The YAML form of a BT.CPP XML tree file (see the module docstring).

    Raises:
        TreeErrors: what the YAML form cannot say (a tree without an ID, a value that is
            not YAML where one is needed, no main tree).
    """
    out = _YamlWriter(file)
    errors: list[TreeError] = []
    trees = [c for c in root.children if c.tag == "BehaviorTree"]
    settings = next((c for c in root.children if c.tag == SETTINGS_TAG), None)
    main = root.attributes.get("main_tree_to_execute")
    if main is None and len(trees) == 1:
        main = trees[0].attributes.get("ID")
    if main is None:
        raise TreeErrors(
            [TreeError(root.loc, 'no main tree: set <root main_tree_to_execute="ID">')]
        )
    out.line("version: 1", root.loc)
    out.line(f"main: {json.dumps(main)}", root.loc)
    if settings is not None:
        for key in ("scene", "scorer", "description"):
            if key in settings.attributes:
                out.line(f"{key}: {json.dumps(settings.attributes[key])}", settings.loc)
        entries = [e for e in settings.children if e.tag == "Entry"]
        if entries:
            out.line("blackboard:", settings.loc)
            for entry in entries:
                value = _yaml_value(entry, "value", limits, errors)
                out.line(f"  {json.dumps(entry.attributes.get('key', ''))}: {value}", entry.loc)
    out.line("trees:", root.loc)
    for tree in trees:
        tree_id = tree.attributes.get("ID")
        if tree_id is None:
            errors.append(TreeError(tree.loc, "a <BehaviorTree> needs an ID"))
            continue
        if len(tree.children) != 1:
            errors.append(
                TreeError(
                    tree.loc, f"tree '{tree_id}' must hold one root node, not {len(tree.children)}"
                )
            )
            continue
        out.line(f"  {json.dumps(tree_id)}:", tree.loc)
        _node_lines(tree.children[0], "    ", out, catalogue, limits, errors)
    if errors:
        raise TreeErrors(errors)
    return out


def _node_lines(node: _XmlNode, indent: str, out: _YamlWriter, catalogue, limits, errors) -> None:
    attributes = dict(node.attributes)
    if node.tag == "SubTree":
        body = {"id": json.dumps(attributes.pop("ID", "")), "name": _name(attributes)}
        ports = {
            json.dumps(k): _yaml_value(node, k, limits, errors)
            for k in attributes
            if not k.startswith("_")
        }
        if ports:
            body["ports"] = "{" + ", ".join(f"{k}: {v}" for k, v in ports.items()) + "}"
        out.line(f"{indent}subtree: {{{_flow(body)}}}", node.loc)
        return
    built_in = _BY_THEIRS.get(node.tag)
    if built_in is not None:
        type_name, name = built_in.ours, _name(attributes)
        params = built_in.params(attributes)  # takes the attributes it reads
        body = {"name": name, **{json.dumps(k): _yaml_flow(v) for k, v in params.items()}}
        body.update({json.dumps(k): json.dumps(v) for k, v in attributes.items()})
    else:
        type_name = node.tag
        name = _name(attributes)
        declared = catalogue.leaves.get(type_name) or catalogue.controls.get(type_name)
        specs = {s.name: s for s in declared.param_specs()} if declared is not None else {}
        body = {"name": name}
        for key, text in attributes.items():
            spec = specs.get(key)
            body[json.dumps(key)] = _yaml_flow(_typed(spec, text) if spec else text)
    control = catalogue.controls.get(type_name)
    if control is None or not node.children:
        if node.children:
            body["children"] = "[]"  # a leaf given children: the loader names the key
        out.line(f"{indent}{json.dumps(type_name)}: {{{_flow(body)}}}", node.loc)
        return
    out.line(f"{indent}{json.dumps(type_name)}:", node.loc)
    for key, value in body.items():
        if not (key == "name" and value == '""'):
            out.line(f"{indent}  {key}: {value}", node.loc)
    if control.kind == "decorator":
        if len(node.children) != 1:
            errors.append(
                TreeError(node.loc, f"'{type_name}' decorates one child, not {len(node.children)}")
            )
            return
        out.line(f"{indent}  child:", node.loc)
        _node_lines(node.children[0], indent + "    ", out, catalogue, limits, errors)
        return
    out.line(f"{indent}  children:", node.loc)
    for child in node.children:
        out.line(f"{indent}    -", child.loc)
        _node_lines(child, indent + "      ", out, catalogue, limits, errors)


def _name(attributes: dict[str, str]) -> str:
    return json.dumps(attributes.pop("name")) if "name" in attributes else '""'


def _flow(body: dict[str, str]) -> str:
    return ", ".join(f"{k}: {v}" for k, v in body.items() if not (k == "name" and v == '""'))


def _typed(spec: ParamSpec, text: str) -> Any:
    """An attribute's text as the value of parameter `spec`; text that is not one stays
    text, for the loader to refuse with its own message."""
    if text.startswith("{") and text.endswith("}"):
        return text
    if spec.kind in ("float", "int"):
        return _number(text)
    if spec.kind == "bool":
        return {"true": True, "false": False}.get(text.lower(), text)
    if spec.kind in ("vector", "list"):
        return [_number(item) for item in text.split(LIST_SEPARATOR)] if text else []
    if spec.optional and text == "":
        return None
    return text


def _yaml_value(node: _XmlNode, key: str, limits: Limits, errors: list[TreeError]) -> str:
    """An untyped attribute (a subtree port, a blackboard entry), read as YAML."""
    text = node.attributes.get(key, "")
    if text.startswith("{") and text.endswith("}") and "," not in text and ":" not in text:
        return json.dumps(text)  # a {key} reference
    value, problems = parse_value(text, f"{node.loc}: '{key}'", limits)
    if problems:
        errors.append(TreeError(node.loc, f"'{key}' is not a YAML value: {problems[0].message}"))
        return "null"
    return _yaml_flow(value)


def load_xml(path: Path, catalogue, limits: Limits = LIMITS):
    """Load a BT.CPP XML tree file as the YAML loader loads a tree file (its Document),
    every problem at its place in the XML."""
    from trrg_bt.tree.loader import load_text

    text, errors = read_file(path, "tree file", limits)
    if text is None:
        raise TreeErrors(errors)
    writer = xml_to_yaml(read_xml(text, str(path), limits), catalogue, str(path), limits)
    try:
        document = load_text(writer.text(), catalogue, str(path), limits)
    except TreeErrors as failed:
        raise TreeErrors(
            [dataclasses.replace(e, location=writer.origin(e.location)) for e in failed.errors]
        ) from None
    for definition in document.trees.values():
        definition.loc = writer.origin(definition.loc)
        for node in _walk(definition.root):
            node.loc = writer.origin(node.loc)
    if document.scorer_loc is not None:
        document.scorer_loc = writer.origin(document.scorer_loc)
    return document


def _walk(node) -> Iterator[Any]:
    stack = [node]
    while stack:
        current = stack.pop()
        yield current
        stack.extend(current.children)
