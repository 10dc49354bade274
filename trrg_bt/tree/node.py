"""Leaf node types: a py_trees Behaviour plus one declaration of its parameters and ports.

Subclass `Action` (or `Condition`), set `type_name`, a frozen `Params` dataclass built
with `trrg_bt.tree.params.param`, and the blackboard `inputs`/`outputs` it uses. Implement
`start()` (the node begins running; `self.params` is resolved) and `update()`.
"""

from __future__ import annotations

import dataclasses
import reprlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import py_trees
from py_trees.common import Status

from trrg_bt.tree.blackboard import Ref
from trrg_bt.tree.context import RunContext
from trrg_bt.tree.params import ParamSpec, ParamValueError, coerce, param_specs


@dataclass(frozen=True)
class Port:
    """A blackboard key a node reads or writes.

    `default_key` may name parameters in braces (`/tactile/{finger}`); YAML can bind
    the port to another key with `port_name: "{key}"`.
    """

    name: str
    doc: str
    default_key: str | None = None


@dataclass(frozen=True)
class NoParams:
    """For node types without parameters."""


class StatusError(TypeError):
    """A node's update() returned something that is not a Status: what the node did is
    unknown, so the run cannot go on (the runner ends it in the safe stop)."""


class RuntimeParamError(RuntimeError):
    """A blackboard value bound to a parameter was missing or invalid when read."""


def resolved_params(
    path: str, params_cls: type, literals: dict[str, Any], refs: dict[str, Ref], blackboard
) -> Any:
    """A node's parameters with those bound to blackboard keys read now, each checked as the
    loader checks a literal; RuntimeParamError naming the node's path and the key if not."""
    specs = {s.name: s for s in param_specs(params_cls)}
    values = dict(literals)
    for name, ref in refs.items():
        if blackboard is None or ref.key not in blackboard:
            raise RuntimeParamError(
                f"{path}: parameter '{name}' reads blackboard key '{ref.key}',"
                " which nothing has written"
            )
        try:
            values[name] = coerce(specs[name], blackboard.get(ref.key))
        except ParamValueError as error:
            raise RuntimeParamError(f"{path}: from '{ref.key}': {error}") from None
    try:
        return params_cls(**values)
    except (TypeError, ValueError) as error:
        raise RuntimeParamError(f"{path}: {error}") from None


class Action(py_trees.behaviour.Behaviour):
    """Base class for leaf node types contributed by plugins."""

    type_name: ClassVar[str] = ""
    Params: ClassVar[type] = NoParams
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    is_condition: ClassVar[bool] = False

    def __init__(
        self,
        name: str,
        path: str | None = None,
        params: dict[str, Any] | None = None,
        ports: dict[str, str] | None = None,
    ):
        super().__init__(name)
        self.path = path or name
        raw = dict(params or {})
        self._bound = {k: v for k, v in raw.items() if isinstance(v, Ref)}
        self._literals = self._checked_literals(
            {k: v for k, v in raw.items() if not isinstance(v, Ref)}
        )
        self._port_templates = dict(ports or {})
        self.ctx: RunContext | None = None
        self.params: Any = None
        self._keys: dict[str, str] = {}
        self._set_params(None if self._bound else self.Params(**self._literals))

    def _checked_literals(self, literals: dict[str, Any]) -> dict[str, Any]:
        """Literal values checked as the loader checks them, also when built in Python."""
        specs = {s.name: s for s in self.param_specs()}
        checked = {}
        for name, value in literals.items():
            if name not in specs:
                known = ", ".join(specs) or "none"
                raise TypeError(f"'{self.type_name}' has no parameter '{name}' (has: {known})")
            try:
                checked[name] = coerce(specs[name], value)
            except ParamValueError as error:
                raise ValueError(f"{self.path}: {error}") from None
        return checked

    @property
    def bound_params(self) -> dict[str, Ref]:
        """Parameters read from blackboard keys when the node starts, by name."""
        return dict(self._bound)

    @property
    def literal_params(self) -> dict[str, Any]:
        """Parameters given as values (checked), by name; the rest take their defaults."""
        return dict(self._literals)

    @classmethod
    def param_specs(cls) -> tuple[ParamSpec, ...]:
        return param_specs(cls.Params)

    @classmethod
    def summary(cls) -> str:
        doc = (cls.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""

    def setup(self, **kwargs: Any) -> None:
        context = kwargs.get("context")
        if not isinstance(context, RunContext):
            raise TypeError(f"{self.path}: setup needs context=RunContext")
        self.ctx = context

    def initialise(self) -> None:
        if self._bound:
            self._set_params(self._resolve_params())
        self.start()

    def _set_params(self, params: Any) -> None:
        """Take resolved parameters (None: not yet known) and work out port keys once.

        Keys that name parameters (`/tactile/{finger}`) wait until the parameters are known.
        """
        self.params = params
        declared = {p.name: p for p in (*self.inputs, *self.outputs)}
        templates = {name: p.default_key or f"/{name}" for name, p in declared.items()}
        templates.update(self._port_templates)
        values = dataclasses.asdict(params) if params is not None else None
        self._keys = {
            name: template if "{" not in template else template.format(**values)
            for name, template in templates.items()
            if "{" not in template or values is not None
        }

    def start(self) -> None:
        """Called when the node begins running, with `self.params` resolved."""

    # py_trees' Behaviour.tick/stop with the same semantics, minus the debug strings
    # they format on every call (a third of a leaf's cost per tick).
    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        new_status = self.update()
        if not isinstance(new_status, Status):
            shown = reprlib.repr(new_status)  # a few dozen characters, whatever it is
            raise StatusError(
                f"update() returned {shown} ({type(new_status).__name__}), not a Status"
            )
        if new_status != Status.RUNNING:
            self.stop(new_status)
        self.status = new_status
        yield self

    def stop(self, new_status: Status) -> None:
        self.terminate(new_status)
        self.status = new_status
        self.iterator = self.tick()

    # --- blackboard access through declared ports -------------------------------------
    def port_key(self, port: str) -> str:
        """The absolute blackboard key `port` is bound to for this node."""
        try:
            return self._keys[port]
        except KeyError:
            if self.params is None:
                raise RuntimeError(
                    f"{self.path}: port '{port}' read before the node started"
                ) from None
            raise KeyError(f"{self.path}: '{self.type_name}' declares no port '{port}'") from None

    def read(self, port: str, default: Any = None) -> Any:
        assert self.ctx is not None, "read() before setup()"
        return self.ctx.blackboard.get(self.port_key(port), default)

    def write(self, port: str, value: Any) -> None:
        assert self.ctx is not None, "write() before setup()"
        self.ctx.blackboard.set(self.port_key(port), value)

    def _resolve_params(self) -> Any:
        assert self.ctx is not None, "initialise() before setup()"
        return resolved_params(
            self.path, self.Params, self._literals, self._bound, self.ctx.blackboard
        )


class Condition(Action):
    """A leaf that only checks: SUCCESS or FAILURE, never RUNNING, commands nothing."""

    is_condition = True
