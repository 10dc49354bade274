"""Typed node parameters declared once, as frozen-dataclass fields.

The same declaration drives YAML validation, the `trrg-nodes` tables and the JSON Schema.
A parameter's unit is the suffix of its name (see `trrg_bt.tree.units`).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
import weakref
from dataclasses import dataclass
from typing import Any

from trrg_bt.errors import brief
from trrg_bt.tree.units import UnitError, parse_quantity, unit_of

REQUIRED: Any = dataclasses.MISSING


def param(
    doc: str,
    default: Any = REQUIRED,
    *,
    range: tuple[float | None, float | None] | None = None,  # noqa: A002 - reads well at call sites
    choices: tuple[Any, ...] | None = None,
) -> Any:
    """Declare one parameter of a node type's `Params` dataclass.

    Args:
        doc: one line saying what the parameter does.
        default: the value when YAML omits it; leave out for a required parameter.
        range: inclusive (low, high) bounds, either may be None; a bound of `math.inf`
            (or `-math.inf`) lets the parameter take that infinity itself.
        choices: the only values accepted.
    """
    metadata = {"doc": doc, "range": range, "choices": choices}
    if isinstance(default, (list, dict)):
        frozen = tuple(default) if isinstance(default, list) else default
        return dataclasses.field(default_factory=lambda: frozen, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclass(frozen=True)
class ParamSpec:
    """Everything known about one parameter, derived from its dataclass field."""

    name: str
    kind: str  # "float", "int", "bool", "str", "vector", "list"
    doc: str
    default: Any = REQUIRED
    optional: bool = False  # accepts null
    range: tuple[float | None, float | None] | None = None
    choices: tuple[Any, ...] | None = None
    length: int | None = None  # for fixed-length vectors
    item_kind: str | None = None  # for lists declared `tuple[float, ...]` and the like

    @property
    def unit(self) -> str | None:
        return unit_of(self.name)

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def type_label(self) -> str:
        label = {"vector": f"vector[{self.length}]"}.get(self.kind, self.kind)
        return f"{label} or null" if self.optional else label


def _kind_of(annotation: Any) -> tuple[str, bool, int | None]:
    """Map a type hint to (kind, optional, vector length)."""
    optional = False
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        optional = len(args) < len(typing.get_args(annotation))
        if len(args) != 1:
            raise TypeError(f"unsupported parameter type {annotation!r}")
        annotation = args[0]
        origin = typing.get_origin(annotation)
    if annotation in (float, int, bool, str):
        return annotation.__name__, optional, None
    if origin is tuple:
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return "list", optional, None
        if args and all(a is float for a in args):
            return "vector", optional, len(args)
    if typing.get_origin(annotation) is typing.Literal:
        return "str", optional, None
    raise TypeError(f"unsupported parameter type {annotation!r}")


# Per declaration class: resolving type hints costs ~70 us, and loading asks for the same
# few classes' specs once per node. Weak keys let classes made in tests go.
_SPECS: weakref.WeakKeyDictionary[type, tuple[ParamSpec, ...]] = weakref.WeakKeyDictionary()
_HINTS: weakref.WeakKeyDictionary[type, dict[str, Any]] = weakref.WeakKeyDictionary()


def param_specs(params_cls: type) -> tuple[ParamSpec, ...]:
    """The ParamSpecs of a frozen dataclass of parameters, in declaration order."""
    specs = _SPECS.get(params_cls)
    if specs is None:
        if not dataclasses.is_dataclass(params_cls):
            raise TypeError(f"{params_cls!r} is not a dataclass")
        hints = type_hints(params_cls)
        specs = tuple(field_spec(f, hints[f.name]) for f in dataclasses.fields(params_cls))
        _SPECS[params_cls] = specs
    return specs


def type_hints(cls: type) -> dict[str, Any]:
    """`typing.get_type_hints(cls)`, resolved once per class (do not change the result)."""
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    return hints


def field_spec(f: dataclasses.Field, hint: Any) -> ParamSpec:
    """The ParamSpec of one dataclass field declared with `param`, its type hint resolved."""
    kind, optional, length = _kind_of(hint)
    if f.default is not dataclasses.MISSING:
        default = f.default
    elif f.default_factory is not dataclasses.MISSING:
        default = f.default_factory()
    else:
        default = REQUIRED
    choices = f.metadata.get("choices")
    if choices is None and typing.get_origin(hint) is typing.Literal:
        choices = typing.get_args(hint)
    return ParamSpec(
        name=f.name,
        kind=kind,
        doc=f.metadata.get("doc", ""),
        default=default,
        optional=optional,
        range=f.metadata.get("range"),
        choices=choices,
        length=length,
        item_kind=_item_kind(hint) if kind == "list" else None,
    )


def _item_kind(hint: Any) -> str | None:
    """The kind of a list's items (`tuple[float, ...]` -> 'float'), None if unchecked."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    item = typing.get_args(hint)[0]
    return item.__name__ if item in (float, int, bool, str) else None


class ParamValueError(ValueError):
    """A parameter value of the wrong type, unit or range."""


def coerce(spec: ParamSpec, value: Any) -> Any:
    """Check `value` against `spec` and return it in the parameter's own type and unit.

    Raises:
        ParamValueError: with a message naming what was expected.
    """
    if value is None:
        if spec.optional:
            return None
        raise ParamValueError(f"'{spec.name}' may not be null (expects {spec.type_label()})")
    if spec.kind in ("float", "int"):
        result = _number(spec, value)
    elif spec.kind == "bool":
        result = _flag(spec, value)
    elif spec.kind == "str":
        result = _text(spec, value)
    elif spec.kind == "vector":
        if not isinstance(value, (list, tuple)) or len(value) != spec.length:
            raise ParamValueError(
                f"'{spec.name}' expects a list of {spec.length} numbers, got {brief(value)}"
            )
        result = tuple(_number(spec, v) for v in value)
    else:  # list
        if not isinstance(value, (list, tuple)):
            raise ParamValueError(f"'{spec.name}' expects a list, got {brief(value)}")
        item = _ITEM_CHECKS.get(spec.item_kind or "")
        result = tuple(value) if item is None else tuple(item(spec, v) for v in value)
    if spec.choices is not None and result not in spec.choices:
        options = ", ".join(repr(c) for c in spec.choices)
        raise ParamValueError(f"'{spec.name}' must be one of {options}, got {brief(value)}")
    return result


def _flag(spec: ParamSpec, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ParamValueError(f"'{spec.name}' expects true or false, got {brief(value)}")
    return value


def _text(spec: ParamSpec, value: Any) -> str:
    if not isinstance(value, str):
        raise ParamValueError(f"'{spec.name}' expects a string, got {brief(value)}")
    return value


def _number(spec: ParamSpec, value: Any, whole: bool | None = None) -> float | int:
    """A number of the parameter's kind (`whole`: of a list's items), units converted."""
    if isinstance(value, bool):
        raise ParamValueError(f"'{spec.name}' expects a number, got {brief(value)}")
    if isinstance(value, str):
        try:
            quantity = parse_quantity(value, spec.unit)
        except UnitError as error:
            raise ParamValueError(f"'{spec.name}': {error}") from None
        if quantity is None:
            raise ParamValueError(
                f"'{spec.name}' expects a number{_in_unit(spec)}, got {brief(value)}"
            )
        value = quantity
    if not isinstance(value, (int, float)):
        raise ParamValueError(
            f"'{spec.name}' expects a finite number{_in_unit(spec)}, got {brief(value)}"
        )
    try:
        finite = math.isfinite(value)
    except OverflowError:  # a whole number past a float's range
        finite = False
    if not finite and not _infinity_allowed(spec, value):
        raise ParamValueError(
            f"'{spec.name}' expects a finite number{_in_unit(spec)}, got {brief(value)}"
        )
    if whole if whole is not None else spec.kind == "int":
        if float(value) != int(value):
            raise ParamValueError(f"'{spec.name}' expects a whole number, got {brief(value)}")
        value = int(value)
    else:
        value = float(value)
    if spec.range is not None:
        low, high = spec.range
        if (low is not None and value < low) or (high is not None and value > high):
            raise ParamValueError(f"'{spec.name}' = {value:g} is out of range {_range_text(spec)}")
    return value


# How each item of a list declared `tuple[<kind>, ...]` is checked: as a parameter of that
# kind would be (numbers converted from units, ranges applying to each item).
_ITEM_CHECKS = {
    "float": lambda spec, value: _number(spec, value, whole=False),
    "int": lambda spec, value: _number(spec, value, whole=True),
    "bool": _flag,
    "str": _text,
}


def _in_unit(spec: ParamSpec) -> str:
    return f" in {spec.unit}" if spec.unit else ""


def _infinity_allowed(spec: ParamSpec, value: float) -> bool:
    """An infinity is a value only where the range names it as its bound (a screw's pitch
    may be `.inf`: a slide); NaN and numbers past a float's range never are."""
    if spec.range is None or not isinstance(value, float) or math.isnan(value):
        return False
    low, high = spec.range
    return value == high == math.inf or value == low == -math.inf


def _range_text(spec: ParamSpec) -> str:
    low, high = spec.range or (None, None)
    low_text = "-inf" if low is None else f"{low:g}"
    high_text = "inf" if high is None else f"{high:g}"
    unit = f" {spec.unit}" if spec.unit else ""
    return f"[{low_text}, {high_text}]{unit}"


def range_text(spec: ParamSpec) -> str:
    """The range as shown in tables, e.g. '[0, 68.3] N', or ''."""
    return _range_text(spec) if spec.range else ""
