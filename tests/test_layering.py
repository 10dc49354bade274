"""The core imports no hardware or simulator SDK, and behaviours never import drivers."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import trrg_bt

ROOT = Path(__file__).parents[1]
SDKS = ("mujoco", "dynamixel_sdk", "rtde_control", "rtde_receive", "rerun", "serial", "cv2")


def test_importing_every_core_module_loads_no_sdk():
    core = [
        f"trrg_bt.{m.name}"
        for m in pkgutil.iter_modules(trrg_bt.__path__)
        if m.name not in ("recorder", "testing")  # rerun on use; pytest plugin
    ]
    script = textwrap.dedent(
        f"""
        import importlib, sys
        for name in {core!r}:
            importlib.import_module(name)
        bad = sorted(m for m in sys.modules if m.split(".")[0] in {SDKS!r})
        assert not bad, bad
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True)


def test_the_mock_and_the_modules_it_shares_with_the_sim_load_no_sdk():
    """The mock runs without MuJoCo, though it moves the arm with the sim's TCP model."""
    script = textwrap.dedent(
        f"""
        import importlib, pkgutil, sys
        import trrg_bt.drivers
        shared = [m.name for m in pkgutil.iter_modules(trrg_bt.drivers.__path__) if not m.ispkg]
        assert "tcp_motion" in shared, shared
        for name in [*shared, "mock.backend"]:
            importlib.import_module("trrg_bt.drivers." + name)
        bad = sorted(m for m in sys.modules if m.split(".")[0] in {SDKS!r})
        assert not bad, bad
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True)


def _imports(folder: Path, package: str) -> set[str]:
    """Every module the files of `folder` (importable as `package`) import, resolved."""
    names = set()
    for path in folder.rglob("*.py"):
        here = [*package.split("."), *path.relative_to(folder).parent.parts]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = here[: len(here) - node.level + 1] if node.level else []
                module = ".".join([*base, *([node.module] if node.module else [])])
                names.add(module)
                names |= {f"{module}.{alias.name}" for alias in node.names}
    return names


def test_behaviours_import_no_driver_or_sdk():
    imported = _imports(ROOT / "plugins", "trrg_bt.plugins")
    assert not [n for n in imported if n.startswith("trrg_bt.drivers")]
    assert not [n for n in imported if n.split(".")[0] in SDKS]


def test_sensors_import_no_driver_or_behaviour():
    imported = _imports(ROOT / "sensors", "trrg_bt.sensors")
    assert not [n for n in imported if n.startswith(("trrg_bt.drivers", "trrg_bt.plugins"))]


def test_the_import_check_sees_relative_and_package_imports(tmp_path: Path):
    (tmp_path / "a.py").write_text("from ..drivers import mock\nfrom trrg_bt import drivers\n")
    imported = _imports(tmp_path, "trrg_bt.plugins")
    assert "trrg_bt.drivers.mock" in imported and "trrg_bt.drivers" in imported
