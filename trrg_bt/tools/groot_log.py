"""A run recorded for Groot2's replay, in BehaviorTree.CPP's FileLogger2 format (`.btlog`).

The file, as BT.CPP v4 writes it: the text `BTCPP4-FileLogger2`, a protocol byte (1), the
XML of the tree as run (uint32 length, then the text: every node with its `_uid`, in
pre-order from 1, and a `TreeNodesModel`), the start as microseconds since the epoch
(int64), then one 9-byte record per status change: microseconds since the start (6 bytes),
the node's uid (uint16) and its new status (uint8: 0 idle, 1 running, 2 success, 3
failure). All little-endian.

What differs from a BT.CPP run: the tree is the built one, subtrees expanded in place (a
subtree's root carries the subtree use's name); times are the run's clock (simulated time
on the simulator), so a replay shows the run at the pace the robot saw it; and the changes
are read once per tick, after it, in pre-order (BT.CPP logs each the moment it happens).
"""

from __future__ import annotations

import struct
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import BinaryIO

from py_trees.common import Status

from trrg_bt.tree.btcpp import BTCPP_FORMAT, BUILT_INS, model_entry
from trrg_bt.tree.control import control_types

HEADER = b"BTCPP4-FileLogger2"
PROTOCOL = 1
STATUS_CODES = {Status.INVALID: 0, Status.RUNNING: 1, Status.SUCCESS: 2, Status.FAILURE: 3}
MAX_NODES = 0xFFFF  # a uid is 16 bits
MAX_TIME_US = (1 << 48) - 1  # 6 bytes of microseconds: 8.9 years
# control types that are BT.CPP nodes whatever their parameters (the log has no parameters)
_PLAIN_BUILT_INS = {
    b.ours: b.theirs
    for b in BUILT_INS
    if b.ours not in ("parallel", "timeout", "delay", "retry", "repeat")
}


class GrootLog:
    """A run observer writing `path` (which must end in `.btlog`, as Groot2 expects)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.suffix != ".btlog":
            raise ValueError(f"'{self.path}': Groot2 reads logs named *.btlog")
        if not self.path.parent.is_dir():
            raise ValueError(f"directory '{self.path.parent}' does not exist")
        self._stream: BinaryIO | None = None
        self._codes: list[int] = []
        self._start_s = 0.0

    def on_start(self, run) -> None:
        nodes = run.tree.nodes
        if len(nodes) > MAX_NODES:
            raise ValueError(
                f"a .btlog numbers at most {MAX_NODES} nodes; the tree has {len(nodes)}"
            )
        text = log_xml(run.tree).encode()
        self._stream = open(self.path, "wb")  # noqa: SIM115 - open for the run, closed in on_end
        self._stream.write(HEADER + bytes([PROTOCOL]) + struct.pack("<I", len(text)) + text)
        self._stream.write(struct.pack("<q", time.time_ns() // 1000))
        self._start_s = run.now_s
        self._codes = [0] * len(nodes)  # every node idle before the first tick

    def on_tick(self, run) -> None:
        self._write_changes(run)

    def on_end(self, run, result) -> None:
        if self._stream is None:
            return
        self._write_changes(run)
        self._stream.close()
        self._stream = None

    def _write_changes(self, run) -> None:
        if self._stream is None:
            return
        elapsed_us = min(MAX_TIME_US, max(0, round((run.now_s - self._start_s) * 1e6)))
        stamp = elapsed_us.to_bytes(6, "little")
        records = []
        for uid, node in enumerate(run.tree.nodes, start=1):
            code = STATUS_CODES.get(node.behaviour.status, 0)
            if code != self._codes[uid - 1]:
                self._codes[uid - 1] = code
                records.append(stamp + struct.pack("<HB", uid, code))
        if records:
            self._stream.write(b"".join(records))


def log_xml(tree) -> str:
    """The built tree as the log's XML: elements nested by depth, uids in pre-order."""
    controls = control_types()
    root = ET.Element("root", {"BTCPP_format": BTCPP_FORMAT, "main_tree_to_execute": "main"})
    main = ET.SubElement(root, "BehaviorTree", {"ID": "main", "_fullpath": ""})
    open_elements: list[ET.Element] = [main]
    used: dict[str, object] = {}
    for uid, node in enumerate(tree.nodes, start=1):
        tag = _PLAIN_BUILT_INS.get(node.type_name, node.type_name)
        name = node.path.rsplit("/", 1)[-1]
        del open_elements[node.depth + 1 :]
        element = ET.SubElement(open_elements[-1], tag, {"name": name, "_uid": str(uid)})
        open_elements.append(element)
        if tag == node.type_name:
            declared = controls.get(node.type_name) or type(node.behaviour)
            if hasattr(declared, "param_specs"):
                used[node.type_name] = declared
    model = ET.SubElement(root, "TreeNodesModel")
    for type_name in sorted(used):
        model.append(model_entry(type_name, used[type_name]))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
