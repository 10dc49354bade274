"""Every tree shipped in trees/ loads and runs to success on the mock backend."""

from __future__ import annotations

from pathlib import Path

import pytest

from trrg_bt.launch import LaunchOptions, launch

TREES = Path(__file__).parents[1] / "trees"
RUNNABLE = sorted(p for p in TREES.rglob("*.yaml") if "lib" not in p.relative_to(TREES).parts)


@pytest.mark.parametrize("path", RUNNABLE, ids=lambda p: str(p.relative_to(TREES)))
def test_tree_runs_to_success(path):
    result = launch(LaunchOptions(tree=path, backend="mock", timeout_s=30.0))
    assert result.outcome == "success", f"{result.failing_path}: {result.message}"


@pytest.mark.parametrize("seed", range(5))
def test_card_pick_ends_holding_exactly_one_card(seed):
    """Judged from the mock's ground truth, not from the tree's own opinion."""
    from trrg_bt.launch import load_tree, make_backend, make_sensors
    from trrg_bt.plugin_manager import load_plugins
    from trrg_bt.runner import RunConfig, run_tree

    plugins = load_plugins()
    tree = load_tree(TREES / "card_pick.yaml", plugins)
    backend = make_backend(plugins, "mock", tree.scene, seed, 100.0)
    result = run_tree(tree, backend, make_sensors(plugins, backend), RunConfig(timeout_s=30.0))
    deck = backend.ground_truth().deck
    assert result.outcome == "success"
    assert deck.phase == "lifted" and deck.cards_held == 1
