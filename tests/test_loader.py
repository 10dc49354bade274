"""Loading trees: structure, keys, subtrees, imports, and every class of load error."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest
from py_trees.common import Status

from trrg_bt.errors import TreeErrors
from trrg_bt.tree.blackboard import Ref
from trrg_bt.tree.builder import build
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.loader import load, load_text
from trrg_bt.tree.node import Action, Port
from trrg_bt.tree.params import param


@dataclass(frozen=True)
class SpinParams:
    finger: str = param("finger to spin", choices=("A", "B"))
    speed_rad_s: float = param("roller speed", 1.0, range=(-10.0, 10.0))
    turns: int = param("whole turns", 1, range=(1, None))
    offset_m: tuple[float, float, float] = param("an offset", [0.0, 0.0, 0.0])


class Spin(Action):
    """Spin a roller (test node)."""

    type_name = "spin"
    Params = SpinParams
    inputs = (Port("tactile", "frame to read", "/tactile/{finger}"),)
    outputs = (Port("done_at_s", "when it finished"),)

    def update(self) -> Status:
        return Status.SUCCESS


CATALOGUE = Catalogue({"spin": Spin})


def doc(body: str) -> str:
    return textwrap.dedent(body).lstrip()


def errors_of(text: str, file: str = "t.yaml") -> list[str]:
    with pytest.raises(TreeErrors) as caught:
        load_text(doc(text), CATALOGUE, file)
    return [str(e) for e in caught.value.errors]


def built(text: str, sets=None):
    document = load_text(doc(text), CATALOGUE, "t.yaml")
    return build(document, CATALOGUE, sets)


def test_paths_are_readable_and_siblings_are_numbered():
    tree = built(
        """
        version: 1
        main: pick
        trees:
          pick:
            sequence:
              children:
                - spin: {finger: A}
                - spin: {finger: B}
                - parallel:
                    policy: success_on_one
                    children:
                      - spin: {finger: A, name: watch}
                      - timeout: {duration_s: 1.0, child: {spin: {finger: B}}}
        """
    )
    paths = [n.path for n in tree.nodes]
    assert paths == [
        "pick",
        "pick/spin",
        "pick/spin_2",
        "pick/parallel",
        "pick/parallel/watch",
        "pick/parallel/timeout",
        "pick/parallel/timeout/spin",
    ]
    assert tree.node("pick/spin_2").behaviour.params.finger == "B"
    assert tree.node("pick/parallel/watch").behaviour.name == "watch"


def test_quantity_strings_convert_to_the_parameter_unit():
    tree = built(
        """
        version: 1
        main: t
        trees:
          t: {spin: {finger: A, speed_rad_s: "180 deg/s"}}
        """
    )
    assert tree.root.params.speed_rad_s == pytest.approx(3.14159265, rel=1e-6)


def test_subtree_ports_remap_keys_and_private_keys_are_namespaced():
    tree = built(
        """
        version: 1
        main: main
        blackboard: {speed: 2.0, /main/spin_twice/unmapped: 1.0, /main/again/unmapped: 1.0}
        trees:
          main:
            sequence:
              children:
                - subtree: {id: spin_twice, ports: {rate: "{speed}", which: B}}
                - subtree: {id: spin_twice, name: again, ports: {rate: "{/global_rate}"}}
          spin_twice:
            sequence:
              children:
                - spin: {finger: A, speed_rad_s: "{rate}"}
                - spin: {finger: A, speed_rad_s: "{unmapped}", done_at_s: "{which}"}
        """
    )
    first = tree.node("main/spin_twice/spin").behaviour
    private = tree.node("main/spin_twice/spin_2").behaviour
    again = tree.node("main/again/spin").behaviour
    assert first.bound_params["speed_rad_s"] == Ref("/speed")
    assert private.bound_params["speed_rad_s"] == Ref("/main/spin_twice/unmapped")
    assert private.port_key("done_at_s") == "/main/spin_twice/which"
    assert again.bound_params["speed_rad_s"] == Ref("/global_rate")
    assert tree.initial_blackboard["/main/spin_twice/which"] == "B"


def test_default_port_keys_fill_in_parameters():
    tree = built(
        """
        version: 1
        main: t
        trees: {t: {spin: {finger: B}}}
        """
    )
    assert tree.root.port_key("tactile") == "/tactile/B"
    assert tree.root.port_key("done_at_s") == "/done_at_s"


def test_set_overrides_blackboard_defaults_and_is_checked_against_parameters():
    text = """
        version: 1
        main: t
        blackboard: {speed: 1.0}
        trees: {t: {spin: {finger: A, speed_rad_s: "{speed}"}}}
        """
    assert built(text, {"speed": 3.0}).initial_blackboard["/speed"] == 3.0
    with pytest.raises(TreeErrors, match=r"out of range"):
        built(text, {"speed": 99.0})


def test_errors_are_all_reported_with_location_path_and_hints():
    messages = errors_of(
        """
        version: 1
        main: pik
        trees:
          pick:
            sequence:
              children:
                - spim: {finger: A}
                - spin: {finger: C, sped_rad_s: 2}
                - spin: {finger: A, speed_deg_s: 90}
                - spin: {finger: A, speed_rad_s: 50}
                - spin: {finger: A, turns: 1.5}
                - spin: {finger: A, speed_rad_s: fast}
                - spin: {finger: A, speed_rad_s: "5 N"}
                - spin: {speed_rad_s: 1}
                - spin: {finger: A, offset_m: [1, 2]}
        """
    )
    expected = [
        "t.yaml:7:11: [pick/spim] unknown node type 'spim' (did you mean 'spin'?)",
        "t.yaml:8:26: [pick/spin] 'finger' must be one of 'A', 'B', got 'C'",
        "t.yaml:8:29: [pick/spin] unknown parameter 'sped_rad_s' for 'spin' (did you mean 'speed_rad_s'?)",
        "t.yaml:9:29: [pick/spin_2] 'spin' has no 'speed_deg_s': it takes speed in rad/s as 'speed_rad_s'",
        "t.yaml:10:42: [pick/spin_3] 'speed_rad_s' = 50 is out of range [-10, 10] rad/s",
        "t.yaml:11:36: [pick/spin_4] 'turns' expects a whole number, got 1.5",
        "t.yaml:12:42: [pick/spin_5] 'speed_rad_s' expects a number in rad/s, got 'fast'",
        "t.yaml:13:42: [pick/spin_6] 'speed_rad_s': '5 N' is in N, but this parameter is in rad/s",
        "t.yaml:14:11: [pick/spin_7] 'spin' needs 'finger' ",
        "t.yaml:15:39: [pick/spin_8] 'offset_m' expects a list of 3 numbers",
        "t.yaml:2:7: main tree 'pik' is not defined (did you mean 'pick'?)",
    ]
    assert len(messages) == len(expected), "\n".join(messages)
    for message, start in zip(messages, expected, strict=True):
        assert message.startswith(start.rstrip()), f"{message!r} !~ {start!r}"


def test_structure_errors():
    messages = errors_of(
        """
        version: 2
        main: t
        trees:
          t:
            sequence:
              childs: []
          u:
            timeout: {children: [spin: {finger: A}]}
          v:
            sequence:
              children:
                - spin:
                  finger: A
          w:
            parallel:
              policy: success_on_selected
              selected: [spiin]
              children: [spin: {finger: A}]
        extra: 1
        """
    )
    joined = "\n".join(messages)
    assert "t.yaml:1:10: unsupported format version 2" in joined
    assert (
        "t.yaml:6:7: [t] unknown parameter 'childs' for 'sequence' (did you mean 'children'?)"
        in joined
    )
    assert "[u] 'timeout' takes one 'child', not 'children'" in joined
    assert "[v] a node is a mapping with one key, its type; found spin, finger;" in joined
    assert "indent the parameters under 'spin:'" in joined
    assert "[w] 'selected' names 'spiin', which is not a child (did you mean 'spin'?)" in joined
    assert "t.yaml:19:1: unknown top-level key 'extra'" in joined


def test_yaml_syntax_and_duplicate_keys():
    assert errors_of("version: 1\ntrees: {t: [\n")[0].startswith("t.yaml:3:1: YAML syntax error")
    messages = errors_of(
        """
        version: 1
        main: t
        trees:
          t: {spin: {finger: A, finger: B}}
        """
    )
    assert messages == ["t.yaml:4:25: duplicate key 'finger' (first at line 4)"]


def test_subtree_errors():
    messages = errors_of(
        """
        version: 1
        main: t
        trees:
          t:
            sequence:
              children:
                - subtree: {id: helpr}
                - subtree: {id: helper, ports: {rat: "{x}"}}
                - subtree: {id: t}
          helper: {spin: {finger: A, speed_rad_s: "{rate}"}}
        """
    )
    joined = "\n".join(messages)
    assert (
        "t.yaml:7:25: [t/helpr] subtree id 'helpr' is not defined (did you mean 'helper'?)"
        in joined
    )
    assert (
        "[t/helper] subtree 'helper' uses no key 'rat' (did you mean 'rate'?); its keys: done_at_s, rate"
        in joined
    )
    assert "[t] subtree cycle: t -> t" in joined


def test_duplicate_tree_ids_across_imports(tmp_path: Path):
    (tmp_path / "lib.yaml").write_text(
        "version: 1\ntrees:\n  helper: {spin: {finger: A}}\n  t: {spin: {finger: B}}\n"
    )
    (tmp_path / "main.yaml").write_text(
        "version: 1\nmain: t\nimports: [lib.yaml]\ntrees:\n  t: {subtree: {id: helper}}\n"
    )
    with pytest.raises(TreeErrors) as caught:
        load(tmp_path / "main.yaml", CATALOGUE)
    (error,) = caught.value.errors
    assert str(error).startswith(f"{tmp_path / 'main.yaml'}:5:3: tree id 't' is defined twice")
    assert "lib.yaml:4:3" in str(error)


def test_imports_are_relative_to_the_importing_file(tmp_path: Path):
    (tmp_path / "common").mkdir()
    (tmp_path / "common" / "moves.yaml").write_text(
        "version: 1\nimports: [more.yaml]\ntrees:\n  a: {subtree: {id: b}}\n"
    )
    (tmp_path / "common" / "more.yaml").write_text("version: 1\ntrees:\n  b: {spin: {finger: A}}\n")
    (tmp_path / "main.yaml").write_text(
        "version: 1\nmain: m\nimports: [common/moves.yaml]\ntrees:\n  m: {subtree: {id: a}}\n"
    )
    tree = build(load(tmp_path / "main.yaml", CATALOGUE), CATALOGUE)
    assert [n.path for n in tree.nodes] == ["m"]
    assert tree.root.params.finger == "A"


def test_missing_unreadable_and_cyclic_imports(tmp_path: Path):
    (tmp_path / "a.yaml").write_text("version: 1\nimports: [b.yaml]\ntrees: {}\n")
    (tmp_path / "b.yaml").write_text("version: 1\nimports: [a.yaml]\ntrees: {}\n")
    (tmp_path / "main.yaml").write_text(
        "version: 1\nmain: m\nimports: [a.yaml, nowhere.yaml]\ntrees:\n  m: {spin: {finger: A}}\n"
    )
    with pytest.raises(TreeErrors) as caught:
        load(tmp_path / "main.yaml", CATALOGUE)
    joined = "\n".join(map(str, caught.value.errors))
    assert "b.yaml:2:11: import cycle: a.yaml -> b.yaml -> a.yaml" in joined
    assert "main.yaml:3:19: imported file 'nowhere.yaml' not found" in joined
    with pytest.raises(TreeErrors, match="cannot read tree file"):
        load(tmp_path / "absent.yaml", CATALOGUE)


def test_explicit_sibling_names_must_differ_and_numbering_skips_them():
    messages = errors_of(
        """
        version: 1
        main: t
        trees:
          t:
            parallel:
              policy: success_on_selected
              selected: [a, a]
              children:
                - spin: {finger: A, name: a}
                - spin: {finger: B, name: a}
        """
    )
    assert any("two children are named 'a' (the first at line 9)" in m for m in messages)
    assert any("'selected' names 'a' twice" in m for m in messages)
    tree = built(
        """
        version: 1
        main: t
        trees:
          t:
            sequence:
              children:
                - spin: {finger: A}
                - spin: {finger: A, name: spin_2}
                - spin: {finger: B}
        """
    )
    assert [n.path for n in tree.nodes] == ["t", "t/spin", "t/spin_2", "t/spin_3"]
    assert tree.node("t/spin_3").behaviour.params.finger == "B"


def test_keys_nothing_sets_and_unknown_set_keys_are_errors():
    text = """
        version: 1
        main: t
        blackboard: {speed: 1.0}
        trees:
          t:
            sequence:
              children:
                - spin: {finger: A, speed_rad_s: "{speed}"}
                - spin: {finger: A, speed_rad_s: "{sped}"}
                - spin: {finger: A, speed_rad_s: "{/sensor/published}"}
        """
    with pytest.raises(TreeErrors) as caught:
        built(text)
    (error,) = caught.value.errors
    assert str(error).startswith(
        "t.yaml:9:11: [t/spin_2] 'speed_rad_s' reads {sped} (/sped), which nothing sets"
    )
    with pytest.raises(TreeErrors) as caught:
        built(text, {"sped": 1.0, "sppeed": 2.0})
    (error,) = caught.value.errors
    assert (
        str(error)
        == "--set sppeed: the tree uses no key '/sppeed' (did you mean 'speed' or 'sped'?)"
    )


def test_subtree_ports_remap_declared_ports():
    tree = built(
        """
        version: 1
        main: t
        trees:
          t: {subtree: {id: s, ports: {done_at_s: "{finished_at}"}}}
          s: {spin: {finger: A}}
        """
    )
    assert tree.root.port_key("done_at_s") == "/finished_at"


def test_status_to_blackboard_keys_follow_the_scope():
    nodes = Catalogue({"spin": Spin})
    text = """
        version: 1
        main: t
        trees:
          t:
            sequence:
              children:
                - subtree: {id: s, ports: {result: "{outcome}"}}
                - subtree: {id: s, name: private}
          s: {status_to_blackboard: {key: "{result}", child: {spin: {finger: A}}}}
        """
    tree = build(load_text(doc(text), nodes, "t.yaml"), nodes)
    assert tree.node("t/s").behaviour.key == "/outcome"
    assert tree.node("t/private").behaviour.key == "/t/private/result"


def test_repeat_zero_times_is_an_error():
    messages = errors_of(
        """
        version: 1
        main: t
        trees:
          t: {repeat: {num_success: 0, child: {spin: {finger: A}}}}
        """
    )
    assert any("num_success is -1 (for ever) or at least 1, not 0" in m for m in messages)
