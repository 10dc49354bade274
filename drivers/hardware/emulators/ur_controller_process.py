"""Starting the UR controller emulator (`ur_controller`) as a subprocess of its own, on its
own loopback address, and talking to it over its control channel (its stdin and stdout,
one JSON object per line): ur_rtde's constructors hold the GIL while they connect, so the
emulator must not share a Python process with the client under test."""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from trrg_bt.hal.arm import Pose

SERVER_MODULE = "trrg_bt.drivers.hardware.emulators.ur_controller"


class EmulatorError(RuntimeError):
    """The emulator did not start or did not answer."""


class URControllerEmulator:
    """A UR controller emulator in a subprocess of its own, on its own loopback address.

    `start()` returns once every port listens. `kill()` makes the controller vanish at once
    (SIGKILL: connections reset, ports close); `close()` ends it politely and is safe to
    call twice.
    """

    def __init__(
        self,
        host: str = "127.0.0.10",
        *,
        remote_control: bool = True,
        robot_mode: str = "RUNNING",
        protective_stop: bool = False,
        unlock_delay_s: float = 5.0,
        start_pose: Pose | None = None,
        silent_rtde: bool = False,
        startup_timeout_s: float = 10.0,
    ):
        self.host = host
        self.startup_timeout_s = startup_timeout_s
        self.args = ["--host", host, "--robot-mode", robot_mode]
        self.args += ["--unlock-delay-s", str(unlock_delay_s)]
        if not remote_control:
            self.args.append("--local-control")
        if protective_stop:
            self.args.append("--protective-stop")
        if silent_rtde:
            self.args.append("--silent-rtde")
        if start_pose is not None:
            self.args += ["--start-pose", *(repr(v) for v in start_pose.as_list())]
        self.process: subprocess.Popen | None = None
        self._lines = bytearray()
        self._channel = threading.Lock()  # one request and its reply at a time

    def start(self) -> URControllerEmulator:
        command = [sys.executable, "-m", SERVER_MODULE, *self.args]
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        ready = self._read_line(self.startup_timeout_s)
        if not ready.get("ready"):
            self.close()
            raise EmulatorError(f"UR controller emulator on {self.host}: {ready.get('error')}")
        return self

    def __enter__(self) -> URControllerEmulator:
        return self.start() if self.process is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def request(self, op: str, timeout_s: float = 5.0, **args: Any) -> dict[str, Any]:
        """One control-channel request and its reply; safe to call from several threads."""
        with self._channel:
            if not self.alive:
                raise EmulatorError(f"UR controller emulator on {self.host} is not running")
            assert self.process is not None and self.process.stdin is not None
            try:
                self.process.stdin.write((json.dumps({"op": op, **args}) + "\n").encode())
                self.process.stdin.flush()
            except (BrokenPipeError, ValueError) as error:  # it exited, or was closed
                raise EmulatorError(f"UR controller emulator on {self.host}: {error}") from None
            reply = self._read_line(timeout_s)
        if not reply.get("ok"):
            raise EmulatorError(f"UR controller emulator: {op}: {reply.get('error')}")
        return reply

    def state(self) -> dict[str, Any]:
        return self.request("state")

    def protective_stop(self, why: str = "control channel") -> None:
        self.request("protective_stop", why=why)

    def drop_connections(self) -> int:
        return int(self.request("drop_connections")["dropped"])

    def freeze(self) -> None:
        """The controller hangs (SIGSTOP): sockets stay open, nothing is sent or answered;
        the kernel still completes new TCP connections."""
        if self.alive:
            assert self.process is not None
            self.process.send_signal(signal.SIGSTOP)

    def thaw(self) -> None:
        if self.alive:
            assert self.process is not None
            self.process.send_signal(signal.SIGCONT)

    def set(self, **settings: Any) -> None:
        """remote_control, robot_mode (int), safety_mode (int), unlock_delay_s."""
        self.request("set", **settings)

    def last_script(self) -> str:
        """The last program a client sent to a script port (ur_rtde's control script)."""
        return str(self.request("last_script")["script"])

    def kill(self) -> None:
        """The controller vanishes: SIGKILL, no goodbye on any socket."""
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(5.0)

    def close(self) -> None:
        process, self.process = self.process, None
        if process is None:
            return
        if process.poll() is None:
            try:
                assert process.stdin is not None
                process.stdin.close()  # EOF: the emulator closes its ports and exits
                process.wait(3.0)
            except (OSError, subprocess.TimeoutExpired):
                process.kill()
                process.wait(5.0)
        for stream in (process.stdin, process.stdout):
            if stream is not None:
                stream.close()

    def _read_line(self, timeout_s: float) -> dict[str, Any]:
        assert self.process is not None and self.process.stdout is not None
        fd = self.process.stdout.fileno()
        deadline = time.monotonic() + timeout_s
        while b"\n" not in self._lines:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise EmulatorError(f"UR controller emulator on {self.host} did not answer")
            with selectors.DefaultSelector() as selector:
                selector.register(fd, selectors.EVENT_READ)
                if not selector.select(remaining):
                    continue
            data = os.read(fd, 65536)
            if not data:
                raise EmulatorError(f"UR controller emulator on {self.host} exited")
            self._lines += data
        line, _, rest = self._lines.partition(b"\n")
        self._lines = bytearray(rest)
        return json.loads(line)
