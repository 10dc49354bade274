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
