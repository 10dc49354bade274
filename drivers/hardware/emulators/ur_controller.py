"""A UR e-Series controller on a loopback address, for the real ur_rtde clients.

ur_rtde's `RTDEControlInterface` and `RTDEReceiveInterface` connect to fixed ports of a
host: the dashboard server (29999), the script server (30002/30003: the URScript they
upload) and RTDE (30004). This emulator serves all of them on one address (127.0.0.10,
.11, ... so that many can run at once), with a robot behind them (`ur_robot.Robot`: a
kinematic TCP, the safety state, the RTDE registers, and ur_rtde's control script re-run
in Python) stepped in 500 Hz frames.

The ur_rtde constructors hold the GIL while they connect, so the emulator must not share
a Python process with its client: `ur_controller_process.URControllerEmulator` starts
it as a subprocess (`python -m trrg_bt.drivers.hardware.emulators.ur_controller --host
127.0.0.10`) and talks to it over its stdin/stdout, one JSON object per line (read the
emulated state, trigger a protective stop, drop every connection, change a setting);
`freeze()` (SIGSTOP) hangs the whole controller and `kill()` makes it vanish.

What is not emulated: the primary/secondary/realtime state streams on 30001-30003 (ur_rtde
does not read them), URScript other than ur_rtde's control script (other programs are
logged, not run), and the dashboard's program files. Dashboard answers follow UR's
documented replies; the refusals in local control are worded by us.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import selectors
import socket
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from trrg_bt.drivers.hardware.emulators.rtde_protocol import (
    INPUT_TYPES,
    OUTPUT_TYPES,
    RTDE_CONTROL_PACKAGE_PAUSE,
    RTDE_CONTROL_PACKAGE_SETUP_INPUTS,
    RTDE_CONTROL_PACKAGE_SETUP_OUTPUTS,
    RTDE_CONTROL_PACKAGE_START,
    RTDE_DATA_PACKAGE,
    RTDE_GET_URCONTROL_VERSION,
    RTDE_REQUEST_PROTOCOL_VERSION,
    TYPE_FORMATS,
    Recipe,
    make_recipe,
    output_getters,
    rtde_message,
    value_count,
)
from trrg_bt.drivers.hardware.emulators.ur_robot import (
    FRAME_S,
    SAFETY_MODES,
    SAFETY_NORMAL,
    SAFETY_PROTECTIVE_STOP,
    Robot,
)
from trrg_bt.drivers.hardware.ur_codes import ROBOT_MODE_RUNNING, ROBOT_MODES
from trrg_bt.hal.arm import Pose

DASHBOARD_PORT = 29999
SCRIPT_PORTS = (30002, 30003)
RTDE_PORT = 30004
PORTS = (DASHBOARD_PORT, *SCRIPT_PORTS, RTDE_PORT)
CONTROLLER_VERSION = (5, 15, 0, 1234)  # URControl / PolyScope 5.15
SERIAL_NUMBER = "20235500001"
DEFAULT_START_POSE = Pose((0.40, 0.0, 0.40), (math.pi, 0.0, 0.0))  # tool z down
_OUT_BUFFER_LIMIT = 256 * 1024  # a client this far behind misses data packages


# --- client connections ----------------------------------------------------------------
@dataclass
class _Connection:
    sock: socket.socket
    kind: str  # "dashboard", "script", "rtde"
    inbox: bytearray = field(default_factory=bytearray)
    outbox: bytearray = field(default_factory=bytearray)
    # RTDE
    protocol_version: int = 1
    outputs: list[Recipe] = field(default_factory=list)
    inputs: dict[int, Recipe] = field(default_factory=dict)
    started: bool = False


class URControllerServer:
    """The emulated controller: its listening sockets, its clients, its robot, its frames."""

    def __init__(self, host: str, robot: Robot, *, silent_rtde: bool = False):
        self.host = host
        self.robot = robot
        self.silent_rtde = silent_rtde  # accept RTDE connections and never answer
        self.selector = selectors.DefaultSelector()
        self.listeners: dict[socket.socket, str] = {}
        self.connections: dict[socket.socket, _Connection] = {}
        self.input_owner: dict[str, _Connection] = {}
        self.getters = output_getters(robot)
        self.running = True

    # sockets
    def listen(self) -> None:
        for port in PORTS:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((self.host, port))
            except OSError:
                sock.close()
                self.close()
                raise
            sock.listen(8)
            sock.setblocking(False)
            kind = {DASHBOARD_PORT: "dashboard", RTDE_PORT: "rtde"}.get(port, "script")
            self.listeners[sock] = kind
            self.selector.register(sock, selectors.EVENT_READ, ("listen", kind))

    def close(self) -> None:
        for conn in list(self.connections.values()):
            self._drop(conn)
        for sock in list(self.listeners):
            self.selector.unregister(sock)
            sock.close()
        self.listeners.clear()
        self.selector.close()

    def drop_connections(self) -> int:
        """Close every client connection (the cable is pulled); the ports keep listening."""
        count = len(self.connections)
        for conn in list(self.connections.values()):
            self._drop(conn)
        self.robot.log(f"dropped {count} connections")
        return count

    def _accept(self, listener: socket.socket, kind: str) -> None:
        try:
            sock, _ = listener.accept()
        except BlockingIOError:
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn = _Connection(sock, kind)
        self.connections[sock] = conn
        self.selector.register(sock, selectors.EVENT_READ, ("client", conn))
        if kind == "dashboard":
            self._send(conn, b"Connected: Universal Robots Dashboard Server\n")

    def _drop(self, conn: _Connection) -> None:
        if conn.sock not in self.connections:
            return
        if conn.kind == "script" and conn.inbox:
            self._take_script(conn, final=True)
        del self.connections[conn.sock]
        for name in [n for n, owner in self.input_owner.items() if owner is conn]:
            del self.input_owner[name]
        self.selector.unregister(conn.sock)
        conn.sock.close()

    def _send(self, conn: _Connection, data: bytes) -> None:
        conn.outbox += data
        self._flush(conn)

    def _flush(self, conn: _Connection) -> None:
        if conn.sock not in self.connections:
            return
        try:
            sent = conn.sock.send(conn.outbox) if conn.outbox else 0
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError:
            self._drop(conn)
            return
        del conn.outbox[:sent]
        events = selectors.EVENT_READ | (selectors.EVENT_WRITE if conn.outbox else 0)
        self.selector.modify(conn.sock, events, ("client", conn))

    def _readable(self, conn: _Connection) -> None:
        try:
            data = conn.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(conn)
            return
        conn.inbox += data
        if conn.kind == "dashboard":
            self._dashboard(conn)
        elif conn.kind == "script":
            self._take_script(conn, final=False)
        elif not self.silent_rtde:
            self._rtde(conn)

    # the loop
    def serve(self) -> None:
        next_frame = time.monotonic()
        while self.running:
            timeout = max(0.0, next_frame - time.monotonic())
            for key, events in self.selector.select(timeout):
                role, what = key.data
                if role == "listen":
                    self._accept(key.fileobj, what)  # type: ignore[arg-type]
                elif role == "control":
                    what.readable()
                else:
                    if events & selectors.EVENT_WRITE:
                        self._flush(what)
                    if events & selectors.EVENT_READ and what.sock in self.connections:
                        self._readable(what)
            now = time.monotonic()
            frames = 0
            while now >= next_frame and frames < 25:
                self.frame()
                next_frame += FRAME_S
                frames += 1
            if now - next_frame > 0.05:  # too far behind (the machine stalled): catch up
                next_frame = now + FRAME_S

    def frame(self) -> None:
        self.robot.frame()
        cache: dict[str, Any] = {}
        for conn in list(self.connections.values()):
            if conn.kind != "rtde" or not conn.started:
                continue
            for recipe in conn.outputs:
                recipe.due += recipe.frequency_hz * FRAME_S
                if recipe.due < 1.0 - 1e-9:
                    continue
                recipe.due -= 1.0
                if len(conn.outbox) > _OUT_BUFFER_LIMIT:
                    continue
                values: list[Any] = []
                for name in recipe.names:
                    if name not in cache:
                        cache[name] = self.getters[name]()
                    value = cache[name]
                    values.extend(value if isinstance(value, list) else (value,))
                payload = recipe.struct.pack(recipe.recipe_id, *values)
                self._send(conn, rtde_message(RTDE_DATA_PACKAGE, payload))

    # dashboard server
    def _dashboard(self, conn: _Connection) -> None:
        while b"\n" in conn.inbox:
            line, _, rest = conn.inbox.partition(b"\n")
            conn.inbox = bytearray(rest)
            command = line.decode("utf-8", "replace").strip()
            if not command:
                continue
            answer = self._dashboard_answer(command)
            self._send(conn, answer.encode() + b"\n")
            if command == "quit":
                self._drop(conn)
                return

    def _dashboard_answer(self, command: str) -> str:
        robot = self.robot
        lower = command.lower()
        mode = ROBOT_MODES.get(robot.robot_mode, "UNKNOWN")
        safety = SAFETY_MODES.get(robot.safety_mode, "UNKNOWN")
        queries = {
            "polyscopeversion": "URSoftware {}.{}.{}.{} (Oct 12 2023)".format(*CONTROLLER_VERSION),
            "version": "Version: {}.{}.{}.{}".format(*CONTROLLER_VERSION),
            "get serial number": SERIAL_NUMBER,
            "get robot model": "UR5",
            "is in remote control": "true" if robot.remote_control else "false",
            "robotmode": f"Robotmode: {mode}",
            "safetymode": f"Safetymode: {safety}",
            "safetystatus": f"Safetystatus: {safety}",
            "programstate": ("PLAYING" if robot.program else "STOPPED") + " <unnamed>",
            "running": f"Program running: {'true' if robot.program else 'false'}",
            "get loaded program": "No program loaded",
            "isprogramsaved": "false <unnamed>",
            "get operational mode": "NONE",
            "quit": "Disconnected",
        }
        if lower in queries:
            return queries[lower]
        if lower.startswith("addtolog"):
            return "Added log message"
        if lower.startswith("popup"):
            return "showing popup"
        if lower == "close popup":
            return "closing popup"
        controls = (
            "play",
            "stop",
            "pause",
            "power on",
            "power off",
            "brake release",
            "unlock protective stop",
            "close safety popup",
            "restart safety",
            "shutdown",
        )
        if lower in controls or lower.startswith("load "):
            if not robot.remote_control:
                return f"Command is not allowed in local control: {command}"
            return self._dashboard_control(lower, command)
        return f"could not understand: '{command}'"

    def _dashboard_control(self, lower: str, command: str) -> str:
        robot = self.robot
        if lower == "stop":
            robot.stop_program("dashboard stop")
            return "Stopped"
        if lower == "play":
            return "Failed to execute: play"  # no program file is loaded on the emulator
        if lower == "pause":
            return "Failed to execute: pause"
        if lower == "power on":
            if robot.robot_mode in (3, 4):
                robot.robot_mode = 5
            return "Powering on"
        if lower == "power off":
            robot.stop_program("power off")
            robot.robot_mode = 3
            return "Powering off"
        if lower == "brake release":
            if robot.robot_mode == 5:
                robot.robot_mode = ROBOT_MODE_RUNNING
            return "Brake releasing"
        if lower == "unlock protective stop":
            return robot.unlock_protective_stop()
        if lower == "close safety popup":
            return "closing safety popup"
        if lower == "restart safety":
            return "Restarting safety"
        if lower == "shutdown":
            self.running = False
            return "Shutting down"
        return f"File not found: {command[5:]}"  # load <file>

    # script server
    def _take_script(self, conn: _Connection, *, final: bool) -> None:
        """A program is complete at its closing top-level `end` (or when the client leaves)."""
        text = conn.inbox.decode("utf-8", "replace")
        while True:
            start = text.find("def ")
            sec = text.find("sec ")
            if sec != -1 and (start == -1 or sec < start):
                start = sec
            if start == -1:
                if final or "\n" in text:
                    if text.strip():  # a primary-interface command such as "stopl(1)"
                        self.robot.log(f"script command not run: {text.strip()[:60]}")
                    text = ""
                break
            end = text.find("\nend\n", start)
            if end == -1:
                if text.endswith("\nend") and final:
                    end = len(text) - 4
                else:
                    break
            self.robot.receive_script(text[start : end + 5])
            text = text[end + 5 :]
        conn.inbox = bytearray(text.encode())

    # RTDE server
    def _rtde(self, conn: _Connection) -> None:
        while len(conn.inbox) >= 3:
            size, kind = struct.unpack_from(">HB", conn.inbox)
            if size < 3:
                self._drop(conn)
                return
            if len(conn.inbox) < size:
                return
            payload = bytes(conn.inbox[3:size])
            del conn.inbox[:size]
            self._answer_rtde(conn, kind, payload)
            if conn.sock not in self.connections:
                return

    def _answer_rtde(self, conn: _Connection, kind: int, payload: bytes) -> None:
        if kind == RTDE_REQUEST_PROTOCOL_VERSION:
            (version,) = struct.unpack(">H", payload[:2])
            accepted = version in (1, 2)
            if accepted:
                conn.protocol_version = version
            self._send(conn, rtde_message(kind, bytes([1 if accepted else 0])))
        elif kind == RTDE_GET_URCONTROL_VERSION:
            self._send(conn, rtde_message(kind, struct.pack(">IIII", *CONTROLLER_VERSION)))
        elif kind == RTDE_CONTROL_PACKAGE_SETUP_OUTPUTS:
            self._setup_outputs(conn, payload)
        elif kind == RTDE_CONTROL_PACKAGE_SETUP_INPUTS:
            self._setup_inputs(conn, payload)
        elif kind == RTDE_CONTROL_PACKAGE_START:
            conn.started = True
            self._send(conn, rtde_message(kind, b"\x01"))
        elif kind == RTDE_CONTROL_PACKAGE_PAUSE:
            conn.started = False
            self._send(conn, rtde_message(kind, b"\x01"))
        elif kind == RTDE_DATA_PACKAGE:
            self._apply_inputs(conn, payload)
        else:
            self.robot.log(f"RTDE message of unknown type {kind} ignored")

    def _setup_outputs(self, conn: _Connection, payload: bytes) -> None:
        frequency = 125.0
        if conn.protocol_version >= 2:
            (frequency,) = struct.unpack(">d", payload[:8])
            payload = payload[8:]
        names = [n for n in payload.decode("utf-8", "replace").split(",") if n]
        types = [OUTPUT_TYPES.get(name, "NOT_FOUND") for name in names]
        ok = names and "NOT_FOUND" not in types and 0 < frequency <= 500
        recipe_id = len(conn.outputs) + 1 if ok else 0
        if ok:
            conn.outputs.append(make_recipe(recipe_id, names, types, frequency))
            self.robot.log(f"RTDE outputs {recipe_id}: {len(names)} at {frequency:g} Hz: {names}")
        else:
            self.robot.log(f"RTDE output setup refused: {dict(zip(names, types, strict=True))}")
        self._send(conn, rtde_message(79, bytes([recipe_id]) + ",".join(types).encode()))

    def _setup_inputs(self, conn: _Connection, payload: bytes) -> None:
        names = [n for n in payload.decode("utf-8", "replace").split(",") if n]
        types = []
        for name in names:
            owner = self.input_owner.get(name)
            if name not in INPUT_TYPES:
                types.append("NOT_FOUND")
            elif owner is not None and owner is not conn:
                types.append("IN_USE")
            else:
                types.append(INPUT_TYPES[name])
        ok = names and all(t in TYPE_FORMATS for t in types)
        recipe_id = 0
        if ok:
            recipe_id = len(conn.inputs) + 1
            conn.inputs[recipe_id] = make_recipe(recipe_id, names, types, 0.0)
            for name in names:
                self.input_owner[name] = conn
        self.robot.log(f"RTDE inputs {recipe_id}: {dict(zip(names, types, strict=True))}")
        self._send(conn, rtde_message(73, bytes([recipe_id]) + ",".join(types).encode()))

    def _apply_inputs(self, conn: _Connection, payload: bytes) -> None:
        recipe = conn.inputs.get(payload[0]) if payload else None
        if recipe is None or len(payload) != recipe.struct.size:
            self.robot.log("RTDE data package for unknown recipe or of wrong size ignored")
            return
        values = list(recipe.struct.unpack(payload)[1:])
        regs = self.robot.registers
        now = self.robot.time_s
        for name, type_name in zip(recipe.names, recipe.types, strict=True):
            count = value_count(type_name)
            value, values = (values[0] if count == 1 else values[:count]), values[count:]
            self.robot.input_updates[name] = now
            if name.startswith("input_int_register_"):
                regs.input_int[int(name.rsplit("_", 1)[1])] = value
            elif name.startswith("input_double_register_"):
                regs.input_double[int(name.rsplit("_", 1)[1])] = value
            elif name == "input_bit_registers0_to_31":
                regs.input_bits = (regs.input_bits & ~0xFFFFFFFF) | value
            elif name == "input_bit_registers32_to_63":
                regs.input_bits = (regs.input_bits & 0xFFFFFFFF) | (value << 32)


# --- the control channel (the emulator's stdin/stdout) ---------------------------------
class ControlChannel:
    """JSON requests on stdin, one reply per line on stdout; EOF on stdin ends the emulator."""

    def __init__(self, server: URControllerServer, fd_in: int, fd_out: int):
        self.server = server
        self.fd_in, self.fd_out = fd_in, fd_out
        self.buffer = bytearray()
        os.set_blocking(fd_in, False)
        server.selector.register(fd_in, selectors.EVENT_READ, ("control", self))

    def reply(self, message: dict[str, Any]) -> None:
        data = (json.dumps(message) + "\n").encode()
        while data:
            written = os.write(self.fd_out, data)
            data = data[written:]

    def readable(self) -> None:
        try:
            data = os.read(self.fd_in, 65536)
        except BlockingIOError:
            return
        if not data:
            self.server.running = False
            return
        self.buffer += data
        while b"\n" in self.buffer:
            line, _, rest = self.buffer.partition(b"\n")
            self.buffer = bytearray(rest)
            try:
                request = json.loads(line)
                self.reply({"ok": True, **self.handle(request)})
            except Exception as error:  # a bad request must not kill the emulator
                self.reply({"ok": False, "error": f"{type(error).__name__}: {error}"})

    def handle(self, request: dict[str, Any]) -> dict[str, Any]:
        server, robot = self.server, self.server.robot
        op = request["op"]
        if op == "state":
            return state_of(server)
        if op == "protective_stop":
            robot.protective_stop(request.get("why", "control channel"))
            return {}
        if op == "drop_connections":
            return {"dropped": server.drop_connections()}
        if op == "set":
            for key in ("remote_control", "robot_mode", "safety_mode", "unlock_delay_s"):
                if key in request:
                    setattr(robot, key, request[key])
            if request.get("safety_mode", SAFETY_NORMAL) != SAFETY_NORMAL:
                robot.arm.halt()  # an emergency stop, a fault...: the arm halts at once
                robot.stop_program(f"safety mode {SAFETY_MODES.get(robot.safety_mode)}")
            return {}
        if op == "last_script":
            return {"script": robot.last_script}
        if op == "quit":
            server.running = False
            return {}
        raise ValueError(f"unknown op {op!r}")


def state_of(server: URControllerServer) -> dict[str, Any]:
    """The emulated robot, as a test reads it."""
    robot = server.robot
    kinds = [c.kind for c in server.connections.values()]
    program = robot.program
    return {
        "time_s": robot.time_s,
        "tcp_pose": robot.arm.pose().as_list(),
        "tcp_speed": robot.arm.tcp_speed(),
        "q": robot.arm.q.tolist(),
        "moving": robot.arm.moving,
        "robot_mode": robot.robot_mode,
        "safety_mode": robot.safety_mode,
        "runtime_state": robot.runtime_state,
        "remote_control": robot.remote_control,
        "program_running": program is not None,
        "controlling_thread": program.controlling if program else None,
        "watchdog_s": program.watchdog_s if program else None,
        "scripts_received": robot.scripts_received,
        "connections": {kind: kinds.count(kind) for kind in ("dashboard", "script", "rtde")},
        "events": robot.events[-50:],
    }


# --- the subprocess ----------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.10")
    parser.add_argument("--local-control", action="store_true", help="not in remote control")
    parser.add_argument("--robot-mode", default="RUNNING", choices=list(ROBOT_MODES.values()))
    parser.add_argument("--protective-stop", action="store_true", help="start protectively stopped")
    parser.add_argument("--unlock-delay-s", type=float, default=5.0)
    parser.add_argument("--start-pose", type=float, nargs=6, metavar="V")
    parser.add_argument("--silent-rtde", action="store_true", help="RTDE accepts, never answers")
    args = parser.parse_args(argv)
    start = Pose.from_list(args.start_pose) if args.start_pose else DEFAULT_START_POSE
    mode = {name: value for value, name in ROBOT_MODES.items()}[args.robot_mode]
    robot = Robot(
        start,
        remote_control=not args.local_control,
        robot_mode=mode,
        safety_mode=SAFETY_PROTECTIVE_STOP if args.protective_stop else SAFETY_NORMAL,
        unlock_delay_s=args.unlock_delay_s,
    )
    server = URControllerServer(args.host, robot, silent_rtde=args.silent_rtde)
    out = sys.stdout.fileno()
    try:
        server.listen()
    except OSError as error:
        os.write(out, (json.dumps({"ready": False, "error": str(error)}) + "\n").encode())
        return 1
    control = ControlChannel(server, sys.stdin.fileno(), out)  # registers with the loop
    control.reply({"ready": True, "host": args.host, "pid": os.getpid()})
    try:
        server.serve()
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
