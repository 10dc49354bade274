"""Commands that only read trees start at once: plugins register their heavy parts
(simulator, perception pipeline, scorers) by name, imported on first use.

How long the commands take is measured by bench/command_startup.py, not asserted here.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.hooks.registries import NodeRegistry, PluginError, Registry, SceneRegistry
from trrg_bt.lazy_import import lazy_module

ROOT = Path(__file__).parents[1]
HEAVY = ("mujoco", "cv2", "scipy", "rerun")

COMMANDS = {
    "trrg-validate": "validate_main(['trees/card_pick.yaml'])",
    "trrg-nodes": "nodes_main([])",
    "trrg-nodes grasp": "nodes_main(['grasp'])",
    "trrg-tree": "tree_main(['trees/card_pick.yaml'])",
}


@pytest.mark.parametrize("command", COMMANDS)
def test_commands_that_read_trees_import_no_simulator_perception_or_numpy(command):
    script = textwrap.dedent(
        f"""
        import contextlib, io, sys
        from trrg_bt.tools.cli import nodes_main, tree_main, validate_main
        with contextlib.redirect_stdout(io.StringIO()):
            code = {COMMANDS[command]}
        assert code == 0, code
        loaded = {{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r})
        if "numpy._core" in sys.modules:  # "numpy" alone may be the lazy stand-in
            loaded.add("numpy")
        print(sorted(loaded))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", f"{command} imported {done.stdout.strip()}"


def test_a_lazy_module_runs_on_first_attribute_use(tmp_path, monkeypatch):
    (tmp_path / "counted_module.py").write_text("import builtins\nbuiltins.RUNS += 1\nVALUE = 7\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr("builtins.RUNS", 0, raising=False)
    monkeypatch.delitem(sys.modules, "counted_module", raising=False)
    import builtins

    module = lazy_module("counted_module")
    assert builtins.RUNS == 0
    assert module.VALUE == 7 and builtins.RUNS == 1
    assert lazy_module("counted_module") is sys.modules["counted_module"]
    with pytest.raises(ModuleNotFoundError, match="no_such_module_here"):
        lazy_module("no_such_module_here")


def test_a_lazy_entry_is_imported_on_first_use(tmp_path, monkeypatch):
    (tmp_path / "lazy_target_module.py").write_text("class Thing:\n    doc = 'a thing'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry: Registry[type] = Registry("backend")
    registry.current_plugin = "lab_plugin"
    registry.add_lazy("thing", "lazy_target_module:Thing", doc="a thing, first line\nmore")

    assert "thing" in registry and registry.names() == ["thing"]
    assert registry.entry("thing").doc == "a thing, first line"
    assert "lazy_target_module" not in sys.modules
    thing = registry["thing"]
    assert thing.__name__ == "Thing" and "lazy_target_module" in sys.modules
    assert registry["thing"] is thing and registry.entry("thing").plugin == "lab_plugin"
    del sys.modules["lazy_target_module"]


def test_a_lazy_entry_that_cannot_be_imported_names_its_plugin():
    registry: Registry[type] = Registry("backend")
    registry.current_plugin = "lab_plugin"
    registry.add_lazy("gone", "a_module_that_is_not_there:Backend")
    with pytest.raises(PluginError, match="plugin 'lab_plugin': 'gone'.*ModuleNotFoundError"):
        registry["gone"]


@pytest.mark.parametrize("target", ["no_colon", "module:", ":attribute", "a b:c", 3])
def test_lazy_targets_are_module_colon_attribute(target):
    with pytest.raises(ValueError, match="package.module:attribute"):
        Registry("backend").add_lazy("x", target)


def test_node_types_and_scenes_are_registered_as_themselves():
    """Validation reads node types' Params, and trrg-nodes scenes' docs: never lazy."""
    with pytest.raises(TypeError, match="node types are registered as classes"):
        NodeRegistry().add_lazy("wait", "trrg_bt.plugins.timing:Wait")
    with pytest.raises(TypeError, match="scenes are registered as Scene objects"):
        SceneRegistry().add_lazy("pen", "trrg_bt.drivers.sim.scenes:build_pen")


def test_every_scene_builder_given_by_name_loads_and_builds_a_config():
    """Scene builders named "module:function" are imported on first build: a misspelt
    one would only show when a run asks for that scene."""
    plugins = load_plugins(environ={})
    named = [
        (name, backend)
        for name in plugins.scenes
        for backend, builder in plugins.scenes[name].builders.items()
        if isinstance(builder, str)
    ]
    assert {("card_deck", "sim"), ("card_deck", "mock"), ("pen", "sim")} <= set(named)
    for name, backend in named:
        assert plugins.scenes[name].build(backend, seed=0) is not None, (name, backend)


def test_every_lazy_entry_of_the_installed_plugins_loads_and_keeps_its_doc():
    """A misspelt target would only show when a run needs it; a registered doc must say
    what the object's own `doc` says."""
    plugins = load_plugins(environ={})
    lazy = [
        (registry.kind, entry)
        for registry in (plugins.backends, plugins.sensors, plugins.controllers, plugins.scorers)
        for entry in registry.entries()
        if entry.target is not None
    ]
    assert {"sim", "mock", "tactile", "card_pick"} <= {entry.name for _, entry in lazy}
    for kind, entry in lazy:
        item = entry.item
        own = (getattr(item, "doc", "") or "").strip().split("\n")[0]
        assert own in ("", entry.doc), f"{kind} '{entry.name}': doc {entry.doc!r} vs {own!r}"
