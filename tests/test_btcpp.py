"""BehaviorTree.CPP v4 XML: every shipped tree exported and read back to the same tree,
the export loaded by BehaviorTree.CPP's own parser, and bad XML refused at its place."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from trrg_bt.errors import TreeErrors
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import catalogue
from trrg_bt.tools.cli import tree_main, validate_main
from trrg_bt.tree.btcpp import to_xml
from trrg_bt.tree.loader import load, load_text

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p for p in (ROOT / "trees").rglob("*.yaml") if "lib" not in p.parts)
CANONICAL = {  # aliases: BT.CPP has one node for each pair, read back as the first name
    "selector": "fallback",
    "reactive_selector": "reactive_fallback",
    "failure_is_success": "force_success",
    "success_is_failure": "force_failure",
}


@pytest.fixture(scope="module")
def nodes():
    return catalogue(load_plugins())


def shape(node) -> tuple:
    """What makes two loaded nodes the same node (positions aside)."""
    return (
        CANONICAL.get(node.type_name, node.type_name),
        node.kind,
        node.name,
        node.path,
        node.params,
        node.ports,
        node.subtree_id,
        node.subtree_ports,
        tuple(shape(child) for child in node.children),
    )


def same_document(a, b) -> None:
    assert (a.main, a.scene, a.scorer, a.description) == (b.main, b.scene, b.scorer, b.description)
    assert a.blackboard == b.blackboard
    assert a.trees.keys() == b.trees.keys()
    for tree_id in a.trees:
        assert shape(a.trees[tree_id].root) == shape(b.trees[tree_id].root), tree_id


def round_trip(document, nodes, tmp_path: Path):
    xml = tmp_path / "tree.xml"
    xml.write_text(to_xml(document, nodes))
    return load(xml, nodes), xml.read_text()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT / "trees")))
def test_every_shipped_tree_comes_back_the_same(path, nodes, tmp_path):
    original = load(path, nodes)
    again, _ = round_trip(original, nodes, tmp_path)
    same_document(original, again)


EVERY_CONTROL = """
version: 1
main: m
scene: pen
scorer: pen_rotate
description: 'every control type, "quoted" & <escaped>'
blackboard: {speed: 1.5, axis: [0.0, 6.0, 0.0], label: "a;b", flag: true, none: null}
trees:
  m:
    reactive_sequence:
      children:
        - parallel:
            policy: success_on_selected
            selected: [first]
            children:
              - roll: {name: first, finger: A, speed_rad_s: "{speed}"}
              - roll: {finger: both, speed_rad_s: 0.5, opposite: true}
              - contact_detected: {finger: A}
        - parallel: {policy: success_on_one, children: [wait: {duration_s: 0.1}, wait: {duration_s: 0.2}]}
        - parallel: {synchronise: false, children: [wait: {duration_s: 0.1}]}
        - timeout: {duration_s: 2.5, child: {wait: {duration_s: 1.0}}}
        - timeout: {duration_s: 0.0015, child: {wait: {duration_s: 1.0}}}
        - delay: {duration_s: 0.25, child: {wait: {duration_s: 0.1}}}
        - retry: {num_failures: 3, child: {wait: {duration_s: 0.1}}}
        - repeat: {num_success: 2, child: {wait: {duration_s: 0.1}}}
        - inverter: {child: {wait: {duration_s: 0.1}}}
        - one_shot: {child: {wait: {duration_s: 0.1}}}
        - status_to_blackboard: {key: done, child: {wait: {duration_s: 0.1}}}
        - selector: {children: [wait: {duration_s: 0.1}]}
        - reactive_selector: {children: [wait: {duration_s: 0.1}]}
        - subtree: {id: s, name: twice, ports: {rate: "{speed}", gain: 0.02, finger: B}}
  s:
    sequence:
      children:
        - roll: {finger: "{finger}", speed_rad_s: "{rate}"}
        - move_linear: {offset_m: [0.0, 0.0, 0.01], speed_m_s: "{gain}"}
"""


def test_every_control_type_and_setting_comes_back_the_same(nodes, tmp_path):
    original = load_text(EVERY_CONTROL, nodes, str(tmp_path / "t.yaml"))
    again, xml = round_trip(original, nodes, tmp_path)
    same_document(original, again)
    root = ET.fromstring(xml)
    main = root.find("BehaviorTree[@ID='m']/ReactiveSequence")
    tags = [child.tag for child in main]
    assert tags[:4] == ["parallel", "Parallel", "parallel", "Timeout"]  # ours where BT.CPP has none
    assert main[3].get("msec") == "2500" and tags[4] == "timeout"  # 1.5 ms: not whole ms
    assert [main[1].get("success_count"), main[1].get("failure_count")] == ["1", "1"]
    assert tags[5:] == [
        "Delay",
        "RetryUntilSuccessful",
        "Repeat",
        "Inverter",
        "one_shot",
        "status_to_blackboard",
        "Fallback",
        "ReactiveFallback",
        "SubTree",
    ]
    subtree = main[-1]
    assert subtree.attrib == {
        "ID": "s",
        "name": "twice",
        "rate": "{speed}",
        "gain": "0.02",
        "finger": '"B"',
    }
    assert main[10].get("key") == "{done}"
    models = {entry.get("ID"): entry for entry in root.find("TreeNodesModel")}
    assert set(models) == {
        "roll",
        "contact_detected",
        "wait",
        "move_linear",
        "parallel",
        "timeout",
        "one_shot",
        "status_to_blackboard",
    }
    assert models["parallel"].tag == "Control" and models["one_shot"].tag == "Decorator"
    assert models["contact_detected"].tag == "Condition"
    speed = models["roll"].find("input_port[@name='speed_rad_s']")
    assert speed.get("type") == "double" and speed.text.endswith("[rad/s]")
    offset = models["move_linear"].find("input_port[@name='offset_m']")
    assert offset.get("type") == "std::vector<double>"


def test_behaviortree_cpp_parses_the_export(nodes, tmp_path):
    """BT.CPP's own parser checks the structure (node types known, a decorator's one
    child, subtree ids). The Python binding registers node types without ports, so the
    nodes are not instantiated: their ports are checked by the import above."""
    btcpp = pytest.importorskip("behaviortreepy")
    for path in SHIPPED:
        xml = to_xml(load(path, nodes), nodes)
        factory = btcpp.BehaviorTreeFactory()
        for entry in ET.fromstring(xml).find("TreeNodesModel"):
            register = {
                "Action": factory.register_simple_action,
                "Condition": factory.register_simple_condition,
                "Decorator": factory.register_simple_decorator,
            }.get(entry.tag)
            if register is None:
                pytest.fail(f"{path.name}: the binding cannot register a {entry.tag}")
            register(entry.get("ID"), lambda node: btcpp.NodeStatus.SUCCESS)
        factory.register_behavior_tree_from_text(xml)
        ids = {e.get("ID") for e in ET.fromstring(xml).iter("BehaviorTree")}
        assert set(factory.registered_behavior_trees()) == ids, path.name


def test_behaviortree_cpp_refuses_a_tree_whose_node_types_it_does_not_know(nodes):
    btcpp = pytest.importorskip("behaviortreepy")
    xml = to_xml(load(ROOT / "trees/pen_rotate.yaml", nodes), nodes)
    with pytest.raises(RuntimeError, match="Node not recognized: grasp"):
        btcpp.BehaviorTreeFactory().register_behavior_tree_from_text(xml)


# --- bad XML ------------------------------------------------------------------------------
HEAD = '<root BTCPP_format="4" main_tree_to_execute="m">\n  <BehaviorTree ID="m">\n'
TAIL = "  </BehaviorTree>\n</root>\n"


def errors_of(text: str, nodes, tmp_path: Path) -> list[str]:
    path = tmp_path / "t.xml"
    path.write_text(text)
    with pytest.raises(TreeErrors) as caught:
        load(path, nodes)
    return [str(e) for e in caught.value.errors]


def test_xml_that_is_not_well_formed_is_refused_at_its_place(nodes, tmp_path):
    (error,) = errors_of(
        HEAD + "    <Sequence>\n      <wait duration_s='1'>\n" + TAIL, nodes, tmp_path
    )
    assert error.startswith(f"{tmp_path / 't.xml'}:5:5: not well-formed XML: mismatched tag")


def test_a_node_type_unknown_or_misspelt_is_named_at_its_element(nodes, tmp_path):
    text = HEAD + '    <Sequence>\n      <wiat duration_s="1"/>\n    </Sequence>\n' + TAIL
    (error,) = errors_of(text, nodes, tmp_path)
    assert error.startswith(f"{tmp_path / 't.xml'}:4:7: [m/wiat] unknown node type 'wiat'")
    assert "did you mean 'wait'" in error


def test_a_bad_value_or_parameter_is_named_at_its_element(nodes, tmp_path):
    text = (
        HEAD
        + "    <Sequence>\n"
        + '      <wait duration_s="soon"/>\n'
        + '      <roll finger="A" sped_rad_s="1.0"/>\n'
        + '      <Timeout msec="later"><wait duration_s="1"/></Timeout>\n'
        + "    </Sequence>\n"
        + TAIL
    )
    first, second, third = errors_of(text, nodes, tmp_path)
    assert first.startswith(f"{tmp_path / 't.xml'}:4:7: [m/wait] 'duration_s' expects a number")
    assert ":5:7: [m/roll]" in second and "did you mean 'speed_rad_s'" in second
    assert ":6:7: [m/timeout] 'duration_s' expects a number in s, got 'later'" in third


def test_a_decorator_with_two_children_and_a_parallel_bt_cpp_has_but_we_do_not(nodes, tmp_path):
    text = (
        HEAD
        + "    <Sequence>\n"
        + '      <Inverter><wait duration_s="1"/><wait duration_s="1"/></Inverter>\n'
        + '      <Parallel success_count="2"><wait duration_s="1"/></Parallel>\n'
        + "    </Sequence>\n"
        + TAIL
    )
    errors = errors_of(text, nodes, tmp_path)
    assert any(":4:7: 'inverter' decorates one child, not 2" in e for e in errors), errors


def test_a_parallel_policy_we_do_not_have_is_refused(nodes, tmp_path):
    text = HEAD + '    <Parallel success_count="2"><wait duration_s="1"/></Parallel>\n' + TAIL
    (error,) = errors_of(text, nodes, tmp_path)
    assert ":3:5: [m] 'policy'" in error and "success_count=2, failure_count=1" in error


def test_a_doctype_is_refused_before_any_entity_is_expanded(nodes, tmp_path):
    laughs = '<!DOCTYPE root [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]>\n'
    (error,) = errors_of(laughs + HEAD + '    <wait duration_s="1"/>\n' + TAIL, nodes, tmp_path)
    assert f"{tmp_path / 't.xml'}:1:" in error and "a DOCTYPE is not read" in error


def test_elements_nested_past_the_limit_are_refused(nodes, tmp_path):
    deep = "<Inverter>" * 300 + '<wait duration_s="1"/>' + "</Inverter>" * 300
    (error,) = errors_of(HEAD + deep + "\n" + TAIL, nodes, tmp_path)
    assert "elements nested more than 200 deep" in error


# --- the commands -----------------------------------------------------------------------
def test_trrg_tree_writes_xml_that_trrg_validate_reads(capsys, tmp_path):
    assert tree_main([str(ROOT / "trees/card_pick.yaml"), "--format", "btcpp"]) == 0
    xml = tmp_path / "card_pick.xml"
    xml.write_text(capsys.readouterr().out)
    assert validate_main([str(xml)]) == 0
    assert "card_pick.xml: ok" in capsys.readouterr().out


def test_set_is_refused_with_the_xml_format(capsys):
    assert tree_main([str(ROOT / "trees/card_pick.yaml"), "--format", "btcpp", "--set", "a=1"]) == 2
    assert "--set" in capsys.readouterr().err


def test_a_node_path_built_from_xml_matches_the_yaml(nodes, tmp_path):
    """Names are written out, so paths (what errors, logs and --set name) do not move."""
    original = load(ROOT / "trees/card_pick.yaml", nodes)
    again, _ = round_trip(original, nodes, tmp_path)
    paths = [n.path for n in _walk(original.trees[original.main].root)]
    assert len(paths) > 5 and paths == [n.path for n in _walk(again.trees[again.main].root)]


def _walk(node):
    yield node
    for child in node.children:
        yield from _walk(child)
