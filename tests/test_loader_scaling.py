"""Loading costs the same per node however large the tree (issue 16: 5,000 `wait` nodes took
6.3 s and 20,000 took 66 s, sibling naming being quadratic and type hints resolved for
every node). bench/loader_scaling.py measures the time per node up to 100,000 nodes."""

from __future__ import annotations

import time
import typing
import weakref
from pathlib import Path

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import catalogue
from trrg_bt.tools.cli import validate_main
from trrg_bt.tree import params
from trrg_bt.tree.builder import build
from trrg_bt.tree.loader import load_text


def wait_sequence(nodes: int) -> str:
    lines = ["version: 1", "main: m", "trees:", "  m:", "    sequence:", "      children:"]
    return "\n".join(lines + ["        - wait: {duration_s: 0.01}"] * nodes) + "\n"


def validation_cpu_s(tmp_path: Path, nodes: int, capsys) -> float:
    path = tmp_path / f"wait_{nodes}.yaml"
    path.write_text(wait_sequence(nodes))
    started = time.process_time()
    assert validate_main([str(path)]) == 0
    cpu_s = time.process_time() - started
    assert f"ok ({nodes + 1} nodes)" in capsys.readouterr().out
    return cpu_s


def test_validating_5000_and_20000_wait_nodes_costs_the_same_per_node(tmp_path, capsys):
    validation_cpu_s(tmp_path, 100, capsys)  # plugins and imports, once
    small = validation_cpu_s(tmp_path, 5_000, capsys) / 5_000
    large = validation_cpu_s(tmp_path, 20_000, capsys) / 20_000
    assert large < 2.0 * small, f"{1000 * small:.3f} then {1000 * large:.3f} ms per node"
    assert 20_000 * large < 10.0  # 66 s before


def test_type_hints_are_resolved_once_per_declaration_not_per_node(monkeypatch):
    nodes = catalogue(load_plugins())  # which checks every node type's declaration
    monkeypatch.setattr(params, "_SPECS", weakref.WeakKeyDictionary())
    monkeypatch.setattr(params, "_HINTS", weakref.WeakKeyDictionary())
    resolved: list[type] = []
    real = typing.get_type_hints

    def counted(cls, *args, **kwargs):
        resolved.append(cls)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(params.typing, "get_type_hints", counted)
    build(load_text(wait_sequence(2_000), nodes), nodes)
    assert len(resolved) == len(set(resolved)) <= 3, resolved  # wait's, the sequence's


def test_default_names_are_numbered_past_the_names_already_taken():
    nodes = catalogue(load_plugins())
    text = (
        "version: 1\nmain: m\ntrees:\n  m:\n    sequence:\n      children:\n"
        "        - wait: {duration_s: 1}\n        - wait: {duration_s: 1, name: wait_3}\n"
        + "        - wait: {duration_s: 1}\n"
        * 3
    )
    tree = build(load_text(text, nodes), nodes)
    assert [n.path for n in tree.nodes] == [
        "m",
        "m/wait",
        "m/wait_3",
        "m/wait_2",
        "m/wait_4",
        "m/wait_5",
    ]
