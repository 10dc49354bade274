"""Human-readable tables of node types, from the same declarations validation uses."""

from __future__ import annotations

from trrg_bt.errors import UsageError, did_you_mean
from trrg_bt.hooks.manager import Plugins
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.params import ParamSpec, range_text


def _table(headers: list[str], rows: list[list[str]]) -> str:
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)
    ]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join(lines)


def node_table(catalogue: Catalogue, plugins: Plugins) -> str:
    """One row per node type: name, kind, the plugin that provides it, summary."""
    rows = []
    for name, cls in sorted(catalogue.leaves.items()):
        kind = "condition" if cls.is_condition else "action"
        rows.append([name, kind, plugins.nodes.entry(name).plugin, cls.summary()])
    for name, control in catalogue.controls.items():
        rows.append([name, control.kind, "core", control.summary()])
    rows.append(["subtree", "subtree", "core", "insert another tree; ports remap its {keys}"])
    return _table(["node type", "kind", "plugin", "what it does"], rows)


def param_rows(specs: tuple[ParamSpec, ...]) -> list[list[str]]:
    rows = []
    for spec in specs:
        default = "required" if spec.required else repr(spec.default)
        allowed = range_text(spec) or (
            ", ".join(map(str, spec.choices)) if spec.choices is not None else ""
        )
        rows.append([spec.name, spec.type_label(), spec.unit or "", default, allowed, spec.doc])
    return rows


def describe_node(name: str, catalogue: Catalogue, plugins: Plugins) -> str:
    """Everything about one node type: parameters, ports, where it comes from."""
    headers = ["parameter", "type", "unit", "default", "range/choices", "doc"]
    if name in catalogue.leaves:
        cls = catalogue.leaves[name]
        out = [
            f"{name} ({'condition' if cls.is_condition else 'action'},"
            f" from plugin '{plugins.nodes.entry(name).plugin}')",
            f"  {cls.summary()}",
            "",
        ]
        out.append(_table(headers, param_rows(cls.param_specs())))
        ports = [["input", p.name, p.default_key or f"{{{p.name}}}", p.doc] for p in cls.inputs]
        ports += [["output", p.name, p.default_key or f"{{{p.name}}}", p.doc] for p in cls.outputs]
        if ports:
            out += ["", _table(["port", "name", "default key", "doc"], ports)]
        return "\n".join(out)
    if name in catalogue.controls:
        control = catalogue.controls[name]
        structure = "children: [...]" if control.kind == "composite" else "child: {...}"
        out = [f"{name} ({control.kind}, core; takes {structure})", f"  {control.summary()}", ""]
        out.append(_table(headers, param_rows(control.param_specs())))
        if control.bound_params:
            named = ", ".join(control.bound_params)
            out += ["", f"  {named} may be a {{key}}: read from the blackboard when it starts"]
        return "\n".join(out)
    if name == "subtree":
        return "subtree (core)\n  subtree: {id: <tree id>, ports: {<key>: '{outer_key}' or value}}"
    raise UsageError(f"no node type '{name}'{did_you_mean(name, catalogue.names())}")


def plugin_table(plugins: Plugins) -> str:
    """What else the plugins provide: backends, sensors, controllers, scenes."""
    rows = []
    for registry in (plugins.backends, plugins.sensors, plugins.controllers, plugins.scenes):
        for entry in registry.entries():  # lazy entries stay unimported
            rows.append([registry.kind, entry.name, entry.plugin, entry.doc])
    return _table(["provides", "name", "plugin", "what it is"], rows)
