"""Discover plugins through entry points and collect what they register.

A manager is built per run (and per test): there is no global plugin state.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import pluggy

from trrg_bt.hooks import specs
from trrg_bt.hooks.registries import (
    ControllerRegistry,
    DuplicateNameError,
    ExperimentRegistry,
    NodeRegistry,
    PluginError,
    Registry,
    SceneRegistry,
)

ENTRY_POINT_GROUP = "trrg_bt"
DISABLE_ENV = "TRRG_BT_DISABLE_PLUGINS"  # comma-separated plugin (entry-point) names

HOOKS = (
    ("trrg_register_nodes", "nodes"),
    ("trrg_register_backends", "backends"),
    ("trrg_register_sensors", "sensors"),
    ("trrg_register_controllers", "controllers"),
    ("trrg_register_scenes", "scenes"),
    ("trrg_register_scorers", "scorers"),
    ("trrg_register_experiments", "experiments"),
)


@dataclass
class Plugins:
    """Everything the loaded plugins registered, one registry per hook."""

    manager: pluggy.PluginManager
    nodes: NodeRegistry = field(default_factory=NodeRegistry)
    backends: Registry[Any] = field(default_factory=lambda: Registry("backend"))
    sensors: Registry[Any] = field(default_factory=lambda: Registry("sensor"))
    controllers: ControllerRegistry = field(default_factory=ControllerRegistry)
    scenes: SceneRegistry = field(default_factory=SceneRegistry)
    scorers: Registry[Any] = field(default_factory=lambda: Registry("scorer"))
    experiments: ExperimentRegistry = field(default_factory=ExperimentRegistry)

    def plugin_names(self) -> list[str]:
        return sorted(name for name, _ in self.manager.list_name_plugin() if name is not None)


def disabled_plugins(environ: dict[str, str] | None = None) -> set[str]:
    raw = (environ if environ is not None else os.environ).get(DISABLE_ENV, "")
    return {name.strip() for name in raw.split(",") if name.strip()}


def make_manager(
    extra: Iterable[Any] = (),
    entry_points: bool = True,
    environ: dict[str, str] | None = None,
) -> pluggy.PluginManager:
    """A plugin manager with the entry-point plugins and `extra` plugin objects.

    Plugins named in $TRRG_BT_DISABLE_PLUGINS are blocked; misspelt hook names are
    rejected by `check_pending`.
    """
    manager = pluggy.PluginManager(specs.PROJECT)
    manager.add_hookspecs(specs)
    for name in disabled_plugins(environ):
        manager.set_blocked(name)
    if entry_points:
        _load_entry_points(manager)
    for plugin in extra:
        name = getattr(plugin, "__name__", None) or type(plugin).__name__
        if not manager.is_blocked(name):
            manager.register(plugin, name=name)
    manager.check_pending()
    return manager


def _load_entry_points(manager: pluggy.PluginManager) -> None:
    """Load each plugin of the group; a broken one is reported by its entry-point name."""
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if manager.is_blocked(entry.name) or manager.get_plugin(entry.name) is not None:
            continue
        try:
            plugin = entry.load()
        except (Exception, SystemExit) as error:
            raise PluginError(_broken(entry.name, f"{type(error).__name__}: {error}")) from error
        manager.register(plugin, name=entry.name)


def _broken(name: str, problem: str) -> str:
    return f"plugin '{name}': {problem} (set {DISABLE_ENV}={name} to run without it)"


def load_plugins(
    extra: Iterable[Any] = (),
    entry_points: bool = True,
    environ: dict[str, str] | None = None,
) -> Plugins:
    """Build a manager and call every registration hook, one plugin at a time.

    Calling each implementation separately lets a duplicate name be reported with
    both plugins' names.
    """
    manager = make_manager(extra, entry_points, environ)
    plugins = Plugins(manager)
    for hook_name, registry_name in HOOKS:
        registry = getattr(plugins, registry_name)
        caller = getattr(manager.hook, hook_name)
        for impl in caller.get_hookimpls():  # in registration order
            registry.current_plugin = impl.plugin_name
            try:
                impl.function(**{registry_name: registry})
            except DuplicateNameError:
                raise
            except (Exception, SystemExit) as error:  # a hook's sys.exit() is its fault too
                problem = f"{hook_name} raised {type(error).__name__}: {error}"
                raise PluginError(_broken(impl.plugin_name, problem)) from error
        registry.current_plugin = "<direct>"
    return plugins
