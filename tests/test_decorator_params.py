"""A repeat's or retry's count from the blackboard (`num_success: "{cycles}"`), read each
time the decorator starts, as BehaviorTree.CPP reads a decorator's input port: set from
`blackboard:`, `--set` or an earlier node, checked at load when known, and named when bad."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from node_helpers import tree
from py_trees.common import Status

from trrg_bt.errors import TreeErrors
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import catalogue
from trrg_bt.testing import make_backend, run_yaml
from trrg_bt.tools.node_docs import describe_node
from trrg_bt.tree.btcpp import to_xml
from trrg_bt.tree.builder import build
from trrg_bt.tree.loader import load, load_text
from trrg_bt.tree.node import Action, Port
from trrg_bt.tree.params import param

COUNT_KEY = "/starts"


class Tally(Action):
    """Count its starts on the blackboard and end with a fixed status (test node)."""

    type_name = "tally"

    @dataclass(frozen=True)
    class Params:
        fail: bool = param("end in FAILURE instead of SUCCESS", False)

    def start(self) -> None:
        self.ctx.blackboard.set(COUNT_KEY, self.ctx.blackboard.get(COUNT_KEY, 0) + 1)

    def update(self) -> Status:
        return Status.FAILURE if self.params.fail else Status.SUCCESS


class DecideCycles(Action):
    """Write a number of cycles to its output port and succeed (test node)."""

    type_name = "decide_cycles"
    outputs = (Port("cycles", "how many cycles to run"),)

    @dataclass(frozen=True)
    class Params:
        value: int = param("the number written", 1)

    def update(self) -> Status:
        self.write("cycles", self.params.value)
        return Status.SUCCESS


DECIDED = tree("""
    sequence:
      children:
        - decide_cycles: {{value: {value}}}
        - repeat:
            name: passes
            num_success: "{{cycles}}"
            child: {{tally: {{}}}}
    """)
REPEAT = """
version: 1
main: t
blackboard: {cycles: 3}
trees:
  t:
    repeat:
      num_success: "{cycles}"
      child: {tally: {}}
"""


@pytest.fixture(scope="module")
def plugins():
    return load_plugins()


def starts(text: str, plugins, sets=None) -> tuple[int, str]:
    backend = make_backend(plugins, "empty")
    try:
        run = run_yaml(text, backend, plugins, sets, extra_nodes=[Tally, DecideCycles])
    finally:
        backend.close()
    return run.blackboard.get(COUNT_KEY, 0), run.result.outcome


def test_the_count_comes_from_the_trees_blackboard_or_set(plugins):
    assert starts(REPEAT, plugins) == (3, "success")
    assert starts(REPEAT, plugins, {"cycles": 7}) == (7, "success")


def test_the_count_is_read_when_the_decorator_starts_so_an_earlier_node_can_write_it(plugins):
    assert starts(DECIDED.format(value=4), plugins) == (4, "success")


def test_a_retry_reads_its_number_of_tries(plugins):
    text = """
        version: 1
        main: t
        blackboard: {tries: 5}
        trees:
          t:
            retry:
              num_failures: "{tries}"
              child: {tally: {fail: true}}
        """
    assert starts(text, plugins) == (5, "failure")
    assert starts(text, plugins, {"tries": 2}) == (2, "failure")


def load_errors(text: str, sets=None) -> list[str]:
    nodes = catalogue(load_plugins(), [Tally, DecideCycles])
    with pytest.raises(TreeErrors) as caught:
        build(load_text(text.lstrip(), nodes, "t.yaml"), nodes, sets)
    return [str(e) for e in caught.value.errors]


def test_a_count_known_at_load_is_checked_there_and_an_unset_key_is_named():
    (error,) = load_errors(REPEAT, {"cycles": 0})
    assert error.startswith("t.yaml:6:5: [t] value of {/cycles} does not fit: num_success is -1")
    (error,) = load_errors(REPEAT, {"cycles": "three"})
    assert error.startswith("t.yaml:6:5: [t] value of {/cycles} does not fit:")
    (error,) = load_errors(REPEAT.replace("blackboard: {cycles: 3}", "blackboard: {cycle: 3}"))
    assert error.startswith("t.yaml:6:5: [t] 'num_success' reads {cycles} (/cycles), which nothing")


def test_a_bad_count_written_during_the_run_stops_it_with_the_nodes_path(plugins):
    backend = make_backend(plugins, "empty")
    try:
        run = run_yaml(DECIDED.format(value=0), backend, plugins, extra_nodes=[Tally, DecideCycles])
    finally:
        backend.close()
    assert run.result.outcome == "error"
    assert "t/passes: num_success is -1 (for ever) or at least 1, not 0" in run.result.message
    assert COUNT_KEY not in run.blackboard  # the child never started


def test_composite_parameters_stay_literal():
    text = tree("""
        parallel:
          policy: "{policy}"
          children: [{tally: {}}]
        """)
    (error,) = load_errors(text)
    assert "'policy' of a composite must be a literal" in error


def test_behaviortree_cpp_export_writes_the_count_as_a_port_and_reads_it_back(tmp_path):
    nodes = catalogue(load_plugins(), [Tally, DecideCycles])
    document = load_text(REPEAT.lstrip(), nodes, "t.yaml")
    xml = to_xml(document, nodes)
    assert 'num_cycles="{cycles}"' in xml
    path = tmp_path / "t.xml"
    path.write_text(xml)
    again = load(path, nodes)
    assert again.trees["t"].root.params == document.trees["t"].root.params


def test_trrg_nodes_says_which_counts_may_be_keys(plugins):
    nodes = catalogue(plugins)
    assert "num_success may be a {key}" in describe_node("repeat", nodes, plugins)
    assert "num_failures may be a {key}" in describe_node("retry", nodes, plugins)
    assert "may be a {key}" not in describe_node("timeout", nodes, plugins)
