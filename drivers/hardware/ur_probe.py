"""Is a UR controller there? Its dashboard, RTDE and script ports asked with our own timeout.

ur_rtde's constructors block, holding the GIL, for as long as a host that accepted the
connection stays silent (their first protocol reads have no timeout), so `URArm.open()`
hands a host to them only once it has answered here: the dashboard's greeting and
PolyScope version on 29999, an RTDE protocol-version request on 30004, a connection to
the script port 30003. Each failure is a StartupError that says which port and how to fix it.
"""

from __future__ import annotations

import socket
import struct

from trrg_bt.errors import StartupError

DASHBOARD_PORT, SCRIPT_PORT, RTDE_PORT = 29999, 30003, 30004
RTDE_REQUEST_PROTOCOL_VERSION = 86  # the RTDE package type, 'V'
_FIX = (
    "check that the controller is switched on and booted, the network cable, and that"
    " arm.host in the hardware file is the controller's address"
)


def probe_controller(host: str, timeout_s: float) -> str:
    """The controller's PolyScope version, once all three ports have answered in time."""
    where = f"UR5e at {host}"
    try:
        with socket.create_connection((host, DASHBOARD_PORT), timeout_s) as sock:
            sock.settimeout(timeout_s)
            greeting = _read_line(sock)
            if "Universal Robots Dashboard Server" not in greeting:
                raise StartupError(
                    f"{where}: port {DASHBOARD_PORT} answered {greeting!r}, not as a UR"
                    f" dashboard server: {_FIX}"
                )
            sock.sendall(b"PolyscopeVersion\n")
            version = _read_line(sock)
    except OSError as error:
        raise StartupError(
            f"{where}: no dashboard server answers on port {DASHBOARD_PORT} within"
            f" {timeout_s:g} s ({error}): {_FIX}"
        ) from error
    try:
        with socket.create_connection((host, RTDE_PORT), timeout_s) as sock:
            sock.settimeout(timeout_s)
            # size, type, then the protocol version asked for: 2
            sock.sendall(struct.pack(">HBH", 5, RTDE_REQUEST_PROTOCOL_VERSION, 2))
            size, kind = struct.unpack(">HB", _read_exactly(sock, 3))
            body = _read_exactly(sock, size - 3)
            if kind != RTDE_REQUEST_PROTOCOL_VERSION or not body or body[0] != 1:
                raise StartupError(f"{where}: the controller refused RTDE protocol version 2")
    except OSError as error:
        raise StartupError(
            f"{where}: RTDE (port {RTDE_PORT}) does not answer within {timeout_s:g} s"
            f" ({error}): restart the controller; {_FIX}"
        ) from error
    try:
        socket.create_connection((host, SCRIPT_PORT), timeout_s).close()
    except OSError as error:
        raise StartupError(
            f"{where}: the script port {SCRIPT_PORT} does not accept connections ({error}): {_FIX}"
        ) from error
    return version


def _read_line(sock: socket.socket) -> str:
    data = bytearray()
    while not data.endswith(b"\n"):
        chunk = sock.recv(1)
        if not chunk:
            raise ConnectionError("connection closed")
        data += chunk
    return data.decode("utf-8", "replace").strip()


def _read_exactly(sock: socket.socket, count: int) -> bytes:
    data = bytearray()
    while len(data) < count:
        chunk = sock.recv(count - len(data))
        if not chunk:
            raise ConnectionError("connection closed")
        data += chunk
    return bytes(data)
