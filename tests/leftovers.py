"""What a test may leave behind, read from /proc: listening ports, child processes, and
processes started with a marker in their environment.

Hardware tests start emulators (ptys, loopback servers, a UR controller subprocess); each
checks with these that nothing of them is left when it ends.
"""

from __future__ import annotations

import os
import socket
import struct
from pathlib import Path


def listening_ports(host: str) -> set[int]:
    """TCP ports something listens on at `host` (any process: /proc/net/tcp)."""
    (address,) = struct.unpack("<I", socket.inet_aton(host))  # as the kernel prints it
    wanted = f"{address:08X}"
    ports = set()
    with open("/proc/net/tcp") as table:
        for line in list(table)[1:]:
            local, _remote, state = line.split()[1:4]
            ip, port = local.split(":")
            if ip == wanted and state == "0A":  # TCP_LISTEN
                ports.add(int(port, 16))
    return ports


def children_of(pid: int | None = None) -> set[int]:
    """The child processes of `pid` (default: this process), zombies included."""
    parent_pid = os.getpid() if pid is None else pid
    children = set()
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as stat:
                parent = int(stat.read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if parent == parent_pid:
            children.add(int(entry))
    return children


def marked_processes(marker: str) -> set[int]:
    """Live processes whose environment carries `marker` (every descendant of a command
    started with it, wherever it has been re-parented)."""
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker.encode() in (entry / "environ").read_bytes():
                    state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
                    if state != "Z":
                        found.add(int(entry.name))
            except OSError:
                continue
    return found
