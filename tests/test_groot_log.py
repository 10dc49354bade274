"""Groot2 replay logs (.btlog): the reader below reads BehaviorTree.CPP's own FileLogger2
file, and the same reader finds in ours the tree as run and every status each node had."""

from __future__ import annotations

import struct
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from py_trees.common import Status

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import LaunchOptions, launch
from trrg_bt.tools.cli import run_main
from trrg_bt.tools.groot_log import GrootLog

ROOT = Path(__file__).resolve().parent.parent
CODES = {0: Status.INVALID, 1: Status.RUNNING, 2: Status.SUCCESS, 3: Status.FAILURE}


def read_btlog(path: Path) -> tuple[ET.Element, int, list[tuple[int, int, int]]]:
    """(the tree's XML, the start in us since the epoch, [(us since start, uid, status)])."""
    data = path.read_bytes()
    header = b"BTCPP4-FileLogger2"
    assert data.startswith(header) and data[len(header)] == 1, data[:20]
    at = len(header) + 1
    (length,) = struct.unpack_from("<I", data, at)
    xml = ET.fromstring(data[at + 4 : at + 4 + length].decode())
    at += 4 + length
    (start_us,) = struct.unpack_from("<q", data, at)
    at += 8
    assert (len(data) - at) % 9 == 0, "a partial transition record"
    records = []
    for offset in range(at, len(data), 9):
        elapsed = int.from_bytes(data[offset : offset + 6], "little")
        uid, status = struct.unpack_from("<HB", data, offset + 6)
        records.append((elapsed, uid, status))
    return xml, start_us, records


def uids(xml: ET.Element) -> dict[int, ET.Element]:
    return {int(e.get("_uid")): e for e in xml.iter() if e.get("_uid") is not None}


def test_the_reader_reads_behaviortree_cpps_own_log(tmp_path):
    btcpp = pytest.importorskip("behaviortreepy")
    factory = btcpp.BehaviorTreeFactory()
    factory.register_simple_action("roll", lambda node: btcpp.NodeStatus.SUCCESS)
    factory.register_simple_condition("contact_detected", lambda node: btcpp.NodeStatus.FAILURE)
    tree = factory.create_tree_from_text(
        '<root BTCPP_format="4" main_tree_to_execute="m"><BehaviorTree ID="m">'
        '<Sequence name="s"><roll/><Fallback><contact_detected/><roll name="again"/>'
        "</Fallback></Sequence></BehaviorTree></root>"
    )
    path = tmp_path / "btcpp.btlog"
    logger = btcpp.FileLogger(tree, str(path))
    assert tree.tick_while_running() == btcpp.NodeStatus.SUCCESS
    # BT.CPP's logger writes from a thread of its own, and what is still queued when it is
    # destroyed may be lost: wait until the transitions are in the file and no more come
    deadline, seen = time.monotonic() + 10.0, -1
    while time.monotonic() < deadline:
        try:
            count = len(read_btlog(path)[2])
        except (AssertionError, ET.ParseError, struct.error, UnicodeDecodeError):
            count = -1  # caught mid-write
        if count > 0 and count == seen:
            break
        seen = count
        time.sleep(0.2)
    del logger
    xml, start_us, records = read_btlog(path)
    nodes = uids(xml)
    assert [nodes[u].tag for u in sorted(nodes)] == [
        "Sequence",
        "roll",
        "Fallback",
        "contact_detected",
        "roll",
    ]
    assert start_us > 1.6e15  # microseconds since 1970: after 2020
    assert {uid for _, uid, _ in records} == set(nodes)
    assert records[0][1:] == (1, 1)  # the root starts running
    assert (4, 3) in [r[1:] for r in records]  # the condition fails
    assert [r[1:] for r in records if r[1] == 1][-2:] == [(1, 2), (1, 0)]
    assert [r[0] for r in records] == sorted(r[0] for r in records)


class StatusesPerTick:
    """Each node's status after every tick and at the end, at the run's time in us."""

    def __init__(self):
        self.seen: list[tuple[int, dict[str, Status]]] = []

    def on_start(self, run):
        self.start_s = run.now_s

    def on_tick(self, run):
        self.seen.append((round((run.now_s - self.start_s) * 1e6), run.statuses()))

    def on_end(self, run, result):
        self.on_tick(run)


def run_logged(tree: str, tmp_path: Path):
    path = tmp_path / "run.btlog"
    watcher = StatusesPerTick()
    options = LaunchOptions(tree=ROOT / tree, backend="mock", seed=3)
    result = launch(options, [GrootLog(path), watcher], load_plugins())
    return result, watcher, read_btlog(path)


@pytest.mark.parametrize("tree", ["trees/pen_rotate.yaml", "trees/tutorial/t04_subtrees.yaml"])
def test_a_replay_of_the_log_gives_every_status_the_run_had(tree, tmp_path):
    result, watcher, (xml, _, records) = run_logged(tree, tmp_path)
    assert result.outcome == "success"
    nodes = uids(xml)
    paths = list(watcher.seen[0][1])
    assert sorted(nodes) == list(range(1, len(paths) + 1))
    assert [nodes[u].get("name") for u in sorted(nodes)] == [p.rsplit("/", 1)[-1] for p in paths]
    replayed = {uid: Status.INVALID for uid in nodes}
    by_time: dict[int, list[tuple[int, int]]] = {}
    for elapsed, uid, status in records:
        by_time.setdefault(elapsed, []).append((uid, status))
    for elapsed, statuses in watcher.seen:
        for uid, status in by_time.pop(elapsed, []):
            replayed[uid] = CODES[status]
        assert [replayed[u] for u in sorted(nodes)] == list(statuses.values()), elapsed
    assert not by_time, "changes logged at times the run never had"


def test_subtrees_are_expanded_and_their_roots_carry_the_uses_name(tmp_path):
    _, _, (xml, _, _) = run_logged("trees/tutorial/t04_subtrees.yaml", tmp_path)
    main = xml.find("BehaviorTree")
    names = [child.get("name") for child in main.find("Sequence")]
    assert names == ["slow_spin", "fast_spin"]
    assert {e.get("ID") for e in xml.find("TreeNodesModel")} >= {"roll"}


def test_a_log_not_named_btlog_or_in_no_directory_is_refused(tmp_path, capsys):
    tree = str(ROOT / "trees/pen_rotate.yaml")
    assert run_main([tree, "--backend", "mock", "--groot-log", str(tmp_path / "run.log")]) == 2
    assert "Groot2 reads logs named *.btlog" in capsys.readouterr().err
    missing = str(tmp_path / "nowhere" / "run.btlog")
    assert run_main([tree, "--backend", "mock", "--groot-log", missing]) == 2
    assert "does not exist" in capsys.readouterr().err
