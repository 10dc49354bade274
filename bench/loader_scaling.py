"""Loader scaling: the time per node of validating ever larger trees, against composing them.

A generated tree of N `wait` nodes in one sequence, N = 1,000, 10,000 and 100,000, is
validated as trrg-validate does it, in-process: loaded (read, parsed, every node checked
against its declaration) and built (py_trees behaviours). The baseline is PyYAML composing
the same file into its node graph (libyaml's parser when installed), the least any reader
of it must do. Times are CPU seconds of this process (a shared machine's other work
stays out of them), the median of `--repeats` runs (10x as many at 1,000 nodes), after a
warm-up.

Targets (issue 16): flat, and <= 0.1 ms per node: the time per node at 100,000 at most
1.5x that at 1,000, and at most 0.1 ms at every size. Trees above the default limits
(`trrg_bt.tree.limits.LIMITS`) are loaded with the limits raised. The last lines time what
the limits allow at most, a file of `values` scalars and a load of `tree_nodes` nodes,
which is how long a file refused at a limit can take: the limits are set so that this
stays under 1 s. It reports; it exits 0 whatever the numbers (1 on an error).

    .venv/bin/python bench/loader_scaling.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

from trrg_bt.errors import TreeErrors
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import catalogue
from trrg_bt.tree.builder import build
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.limits import LIMITS
from trrg_bt.tree.loader import load
from trrg_bt.tree.yaml_source import parse

SIZES = (1_000, 10_000, 100_000)
TARGET_MS_PER_NODE = 0.1
TARGET_FLATNESS = 1.5
REFUSAL_TARGET_S = 1.0
RAISED = dataclasses.replace(LIMITS, file_bytes=1 << 28, values=10**8, tree_nodes=10**7)
COMPOSER = yaml.CSafeLoader if getattr(yaml, "__with_libyaml__", False) else yaml.SafeLoader


def wait_sequence(nodes: int) -> str:
    lines = ["version: 1", "main: m", "trees:", "  m:", "    sequence:", "      children:"]
    return "\n".join(lines + ["        - wait: {duration_s: 0.01}"] * nodes) + "\n"


def cpu_s(action) -> tuple[float, object]:
    started = time.process_time()
    result = action()
    return time.process_time() - started, result


def compose(path: Path) -> None:
    loader = COMPOSER(path.read_text())
    try:
        loader.get_single_node()
    finally:
        loader.dispose()


def measure(path: Path, nodes: Catalogue, repeats: int) -> dict[str, float]:
    """Median CPU seconds of composing, loading and building the tree at `path`."""
    times: dict[str, list[float]] = {"compose": [], "load": [], "build": []}
    for _ in range(repeats):
        times["compose"].append(cpu_s(lambda: compose(path))[0])
        load_s, document = cpu_s(lambda: load(path, nodes, RAISED))
        times["load"].append(load_s)
        times["build"].append(cpu_s(lambda: build(document, nodes))[0])  # noqa: B023
    return {name: statistics.median(values) for name, values in times.items()}


def refusal_times(nodes: Catalogue, directory: Path) -> tuple[float, float]:
    """CPU seconds to refuse a file just past the value limit, and a tree just past the
    node limit (bare node names: one value each, so the node limit is met first)."""
    scalars = "many: [" + "1, " * (LIMITS.values + 1) + "1]\n"
    values_s = cpu_s(lambda: parse(scalars, "values.yaml"))[0]
    lines = ["version: 1", "main: m", "trees:", "  m:", "    sequence:", "      children:"]
    path = directory / "nodes.yaml"
    path.write_text("\n".join(lines + ["        - stop_rollers"] * (LIMITS.tree_nodes + 1)))
    started = time.process_time()
    try:
        load(path, nodes)
    except TreeErrors:
        pass
    return values_s, time.process_time() - started


def report(rows: dict[int, dict[str, float]], refusals: tuple[float, float], repeats: int):
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print("Loader scaling: CPU time per node of validating N `wait` nodes, against composing")
    print(
        f"  {datetime.date.today()}, Python {platform.python_version()}, {platform.machine()},"
        f" {os.cpu_count()} CPUs, load average {load:.2f}; PyYAML {yaml.__version__}"
        f" ({COMPOSER.__name__}); medians of {repeats} runs or more\n"
    )
    print(
        f"  {'nodes':>8} {'compose':>8} {'load':>8} {'build':>8} {'validate':>9}"
        f" {'x compose':>10} {'x at 1,000':>11}  target (ms per node)"
    )
    first = None
    verdicts = []
    for count, times in rows.items():
        per_node = {name: 1000 * value / count for name, value in times.items()}
        validate = per_node["load"] + per_node["build"]
        first = first or validate
        flat = validate / first
        ok = validate <= TARGET_MS_PER_NODE and flat <= TARGET_FLATNESS
        verdicts.append(ok)
        print(
            f"  {count:>8,} {per_node['compose']:>8.4f} {per_node['load']:>8.4f}"
            f" {per_node['build']:>8.4f} {validate:>9.4f} {validate / per_node['compose']:>10.2f}"
            f" {flat:>11.2f}  {'PASS' if ok else 'FAIL'}"
        )
    print(
        f"\n  target: validate <= {TARGET_MS_PER_NODE:g} ms per node at every size, and at"
        f" most {TARGET_FLATNESS:g}x its time per node at 1,000: "
        + ("PASS" if all(verdicts) else "FAIL")
    )
    values_s, nodes_s = refusals
    print(
        f"\n  the limits: refusing a file of {LIMITS.values + 1:,} scalars (limit 'values')"
        f" took {values_s:.2f} s, a tree of {LIMITS.tree_nodes + 1:,} nodes (limit"
        f" 'tree_nodes') {nodes_s:.2f} s; target under {REFUSAL_TARGET_S:g} s: "
        + ("PASS" if max(refusals) < REFUSAL_TARGET_S else "FAIL")
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of each size")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    nodes = catalogue(load_plugins())
    rows = {}
    with tempfile.TemporaryDirectory() as directory:
        for count in SIZES:
            path = Path(directory) / f"wait_{count}.yaml"
            path.write_text(wait_sequence(count))
            if count == SIZES[0]:
                measure(path, nodes, 1)  # warm-up: first calls compile and cache
            # small trees take milliseconds: more runs of them for a steady median
            repeats = args.repeats * max(1, SIZES[-1] // count // 10)
            rows[count] = measure(path, nodes, repeats)
        refusals = refusal_times(nodes, Path(directory))
    report(rows, refusals, args.repeats)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
