"""YAML files of declared settings, such as the hardware file: read with the tree
language's positions, units and ranges, so a mistake in one is reported like a mistake in
a tree (`file:line:col`, the setting's dotted path, a did-you-mean).

A settings type is a frozen dataclass whose fields are either settings declared with
`trrg_bt.tree.params.param` or sections: fields whose type is another such dataclass (a
section with no required setting may be left out), or a list of them (`tuple[Section,
...]`, declared with `param` for its doc and default). `settings_schema` derives the JSON
Schema for editors from the same declaration.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any, TypeVar

from trrg_bt.errors import TreeError, TreeErrors, brief, did_you_mean
from trrg_bt.tree.limits import LIMITS, Limits
from trrg_bt.tree.params import ParamSpec, ParamValueError, coerce, field_spec, type_hints
from trrg_bt.tree.schema import QUANTITY_PATTERN
from trrg_bt.tree.yaml_source import Located, parse, read_file

Settings = TypeVar("Settings")


def load_settings(
    path: str | Path, settings_type: type[Settings], limits: Limits = LIMITS
) -> Settings:
    """The settings in the YAML file at `path`, checked against `settings_type`; read
    within the same limits as a tree file.

    Raises:
        TreeErrors: every problem found, each with its position and dotted path.
    """
    path = Path(path)
    text, errors = read_file(path, "the settings file", limits)
    if text is None:
        raise TreeErrors(errors)
    return parse_settings(text, str(path), settings_type, limits)


def parse_settings(
    text: str, file: str, settings_type: type[Settings], limits: Limits = LIMITS
) -> Settings:
    """`load_settings` for text already read (`file` names it in errors)."""
    root, errors = parse(text, file, limits)
    if root is None:
        raise TreeErrors(errors)
    settings = _section(root, settings_type, "", errors, limits.errors)
    if errors:
        if len(errors) > limits.errors:
            note = f"stopped after {limits.errors} problems: fix these and load again"
            errors = [*errors[: limits.errors], TreeError(None, note)]
        raise TreeErrors(errors)
    return settings


def is_section(hint: Any) -> bool:
    """Whether a field of this type is a section (a nested settings dataclass)."""
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def section_list_item(hint: Any) -> type | None:
    """The section type of a field that is a list of sections (`tuple[Section, ...]`)."""
    if typing.get_origin(hint) is not tuple:
        return None
    args = typing.get_args(hint)
    if len(args) == 2 and args[1] is Ellipsis and is_section(args[0]):
        return args[0]
    return None


def _section(
    located: Located, cls: type, path: str, errors: list[TreeError], max_errors: int
) -> Any:
    where = path or None
    if not located.is_map:
        errors.append(
            TreeError(
                located.loc, f"expects a mapping of settings, got {brief(located.plain())}", where
            )
        )
        return None
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    errors_before = len(errors)
    for key in located.value:
        if key not in fields and len(errors) <= max_errors:  # past it, only the count matters
            errors.append(
                TreeError(
                    located.key_locs[key],
                    f"unknown setting '{key}'{did_you_mean(key, fields)};"
                    f" known here: {', '.join(fields)}",
                    _join(path, key),
                )
            )
    values: dict[str, Any] = {}
    for name, f in fields.items():
        hint = hints[name]
        item = located.value.get(name)
        if item is None:
            missing = _missing(f, hint)
            if missing:
                errors.append(
                    TreeError(located.loc, f"missing setting '{name}' ({missing})", where)
                )
            continue
        if is_section(hint):
            values[name] = _section(item, hint, _join(path, name), errors, max_errors)
            continue
        item_type = section_list_item(hint)
        if item_type is not None:
            values[name] = _section_list(item, item_type, _join(path, name), errors, max_errors)
            continue
        values[name] = _value(item, field_spec(f, hint), _join(path, name), errors)
    if len(errors) > errors_before:
        return None
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:  # a cross-field check in __post_init__
        errors.append(TreeError(located.loc, str(error), where))
        return None


def _section_list(
    located: Located, cls: type, path: str, errors: list[TreeError], max_errors: int
) -> tuple[Any, ...] | None:
    if not located.is_list:
        errors.append(
            TreeError(
                located.loc, f"expects a list of sections, got {brief(located.plain())}", path
            )
        )
        return None
    sections = tuple(
        _section(item, cls, f"{path}[{index}]", errors, max_errors)
        for index, item in enumerate(located.value)
    )
    return None if any(section is None for section in sections) else sections


def _value(item: Located, spec: ParamSpec, path: str, errors: list[TreeError]) -> Any:
    if not item.readable:
        return None  # its error is already reported
    try:
        return coerce(spec, item.plain())
    except ParamValueError as error:
        errors.append(TreeError(item.loc, str(error), path))
        return None


def _missing(f: dataclasses.Field, hint: Any) -> str:
    """Why leaving `f` out is an error ('' if it has a default)."""
    if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
        return ""
    if is_section(hint):
        return f"a section: {(hint.__doc__ or '').strip().splitlines()[0]}"
    return f.metadata.get("doc", "required")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def settings_schema(settings_type: type, title: str) -> dict[str, Any]:
    """A draft 2020-12 JSON Schema of files of `settings_type`, for editors."""
    schema = _section_schema(settings_type)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, **schema}


def _section_schema(cls: type) -> dict[str, Any]:
    hints = type_hints(cls)
    properties: dict[str, Any] = {}
    required = []
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        item_type = section_list_item(hint)
        if is_section(hint):
            properties[f.name] = _section_schema(hint)
        elif item_type is not None:
            properties[f.name] = {
                "description": f.metadata.get("doc", ""),
                "type": "array",
                "items": _section_schema(item_type),
            }
        else:
            properties[f.name] = _setting_schema(field_spec(f, hint))
        if _missing(f, hint):
            required.append(f.name)
    return {
        "type": "object",
        "description": (cls.__doc__ or "").strip().splitlines()[0],
        "properties": properties,
        "required": required,
        "additionalProperties": False,
    }


def _setting_schema(spec: ParamSpec) -> dict[str, Any]:
    unit = f" [{spec.unit}]" if spec.unit else ""
    literal: dict[str, Any] = {
        "float": {"type": "number"},
        "int": {"type": "integer"},
        "bool": {"type": "boolean"},
        "str": {"type": "string"},
    }.get(spec.kind, {"type": "array"})
    if spec.range and spec.kind in ("float", "int"):
        low, high = spec.range
        if low is not None and math.isfinite(low):
            literal["minimum"] = low
        if high is not None and math.isfinite(high):
            literal["maximum"] = high
    if spec.choices is not None:
        literal["enum"] = list(spec.choices)
    alternatives = [literal]
    if spec.kind in ("float", "int"):
        alternatives.append({"type": "string", "pattern": QUANTITY_PATTERN})
    if spec.optional:
        alternatives.append({"type": "null"})
    schema: dict[str, Any] = {"description": spec.doc + unit, "anyOf": alternatives}
    if not spec.required:
        schema["default"] = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    return schema
