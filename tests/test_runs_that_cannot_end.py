"""trrg-run warns, in one line, when nothing bounds a run: no timeout anywhere in the tree
and a simulated backend, which nobody watches at the hand; --timeout-s bounds it."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import LaunchOptions, can_time_out, load_tree, unbounded_run_warning
from trrg_bt.tools import cli

ROOT = Path(__file__).parents[1]
WARNING = (
    "warning: nothing in tree 't' times out (no timeout decorator, no node with a timeout_s)"
    " and backend 'mock' is simulated: the run may never end; bound it with --timeout-s"
)


def write_tree(tmp_path: Path, body: str, top: str = "") -> Path:
    tree = tmp_path / "t.yaml"
    tree.write_text(f"version: 1\nmain: t\nscene: empty\n{top}trees:\n  t: {body}\n")
    return tree


def test_a_tree_without_a_timeout_on_a_simulated_backend_is_warned_about_once(tmp_path, capsys):
    tree = write_tree(tmp_path, "{roll: {finger: A, speed_rad_s: 1.0, duration_s: 0.1}}")
    assert cli.run_main([str(tree), "--backend", "mock", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == [WARNING]


def test_timeout_s_bounds_the_run_and_silences_the_warning(tmp_path, capsys):
    spin = write_tree(tmp_path, "{roll: {finger: A, speed_rad_s: 1.0}}")  # never ends by itself
    assert cli.run_main([str(spin), "--backend", "mock", "--quiet", "--timeout-s", "0.3"]) == 3
    captured = capsys.readouterr()
    assert "warning" not in captured.err
    assert "TIMEOUT (exit code 3)" in captured.out and "run timed out after 0.3 s" in captured.out


@pytest.mark.parametrize(
    ("body", "top", "bounded"),
    [
        ("{timeout: {duration_s: 1.0, child: {roll: {finger: A, speed_rad_s: 1.0}}}}", "", True),
        ("{grasp: {force_n: 3.0}}", "", True),  # its timeout_s has a default
        ("{watch_shear_transient: {finger: A}}", "", False),  # timeout_s null: waits for ever
        ("{watch_shear_transient: {finger: A, timeout_s: 2.0}}", "", True),
        (
            '{watch_shear_transient: {finger: A, timeout_s: "{limit_s}"}}',
            "blackboard:\n  limit_s: 2.0\n",
            True,
        ),
        (
            "{sequence: {children: [{wait: {duration_s: 1.0}}, {roll: {finger: A, speed_rad_s: 1}}]}}",
            "",
            False,
        ),
    ],
    ids=["decorator", "default", "null", "set", "bound", "none"],
)
def test_what_counts_as_a_timeout(tmp_path, body, top, bounded):
    tree = load_tree(write_tree(tmp_path, body, top), load_plugins())
    assert can_time_out(tree) is bounded


def test_no_warning_for_real_time_backends_tick_limits_or_shipped_trees(tmp_path):
    plugins = load_plugins()
    spin = load_tree(write_tree(tmp_path, "{roll: {finger: A, speed_rad_s: 1.0}}"), plugins)
    options = LaunchOptions(tree=Path("t.yaml"))
    simulated = SimpleNamespace(name="sim", realtime=False)
    assert unbounded_run_warning(spin, simulated, options) is not None
    hardware = SimpleNamespace(name="hardware", realtime=True)  # an operator at the hand
    assert unbounded_run_warning(spin, hardware, options) is None
    limited = LaunchOptions(tree=Path("t.yaml"), max_ticks=100)
    assert unbounded_run_warning(spin, simulated, limited) is None
    for path in sorted((ROOT / "trees").glob("*.yaml")):
        assert can_time_out(load_tree(path, plugins)), path
